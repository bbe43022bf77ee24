"""Equilibrium (no-flow) vesicle shapes: minimise W at fixed area and volume.

Method. W and the reduced volume nu are scale invariant, so minimising W at fixed A and V
is minimising W at fixed nu followed by an exact rescaling to the area. The vertices move
along their current normals, x <- x + s n, by a preconditioned projected descent:

    d = -P^-1 (G - J^T lam),  lam = (J P^-1 J^T)^-1 J P^-1 G,

G_i = dW/dx_i . n_i (exact gradient of the discrete Juelicher energy, ``helfrich``, plus the
area-difference term of ``ade`` when the vesicle has one),
J the normal components of the constraint gradients, P = M + C M^-1 C (lumped mass plus
the cotangent bilaplacian: the leading, h^-4-stiff part of the Hessian of W, so the
iteration count stays moderate under refinement). Each trial step is projected back onto
the constraints by Newton along P^-1 J^T and accepted by Armijo backtracking; the step is
capped at a fraction of the shortest edge so triangles cannot fold.

Constraints: nu = nu0 and, with ``axisymmetric=True``, the second moments of the vertex
cloud that keep the shape symmetric about its axis (x for a prolate, z for an oblate:
m_yy - m_zz, m_xy, m_xz, m_yz for x). At a symmetric stationary point their multipliers are
zero, so they do not change the equilibrium; they keep the oblate branch - a saddle towards
non-axisymmetric shapes for these nu - reachable, and the prolate on its axis.

Mesh quality: during the first part of the descent the vertices are also smoothed
tangentially (moved in the tangent plane towards the centroid of their neighbours), which
changes the shape only at O(h^2) and is corrected by the following steps; the final phase
is pure descent, so the result is a stationary point of the discrete energy. The sweeps are
not checked against the energy: where they raise W faster than the descent lowers it (the long
prolate at level 3, nu 0.64; a strong ADE term, docs/ade.md) the stagnation test
stops at their balance, above the lowest W reached, and the report says ``converged=False``.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import geometry as geo
from .curvature import cotangent_weights, neighbour_mean, topology, vertex_area_weights
from .ade import ADE, ade_energy_and_gradient
from .helfrich import energy_and_gradient
from .vesicle import Vesicle


@dataclass
class RelaxReport:
    """Outcome of ``relax``: iterations, energy, constraint errors and mesh quality."""

    iterations: int
    energy: float
    reduced_energy: float           # W / 8 pi
    area_rel_error: float
    volume_rel_error: float
    min_angle_deg: float
    seconds: float
    converged: bool                 # stopped by its tests within tol x W of the lowest W it reached
    axis: int | None
    history: list[float] = field(default_factory=list)   # W per iteration
    predicted: list[float] = field(default_factory=list)  # |G.d|/W per iteration
    area_difference: float = float("nan")                 # reduced Delta a of the result (``ade``)


SMOOTH_BETA = 0.5


def membrane_energy_and_gradient(ade: ADE | None) -> Callable[[np.ndarray, np.ndarray], tuple[float, np.ndarray]]:
    """(v, f) -> (W, dW/dx): the discrete Helfrich energy, plus W_ADE for a membrane with ``ade``."""
    if ade is None:
        return energy_and_gradient

    def total(v: np.ndarray, f: np.ndarray) -> tuple[float, np.ndarray]:
        W, g = energy_and_gradient(v, f)
        Wa, ga = ade_energy_and_gradient(v, f, ade)
        return W + Wa, g + ga
    return total

Constraint = Callable[[np.ndarray], tuple[float, np.ndarray]]


def _nu_constraint(f: np.ndarray, nu0: float) -> Constraint:
    def c(v: np.ndarray) -> tuple[float, np.ndarray]:
        A, V = geo.total_area(v, f), geo.enclosed_volume(v, f)
        nu = geo.reduced_volume(A, V)
        _, _, gA, gV = geo.area_volume_and_gradients(v, f)
        return nu - nu0, nu * (gV / V - 1.5 * gA / A)
    return c


def _moment_constraint(a: int, b: int, sign_bb: int | None, target: float) -> Constraint:
    """m_ab (or m_aa - m_bb when sign_bb is set) of the vertex cloud, m = <x x^T> - <x><x>^T."""
    def c(v: np.ndarray) -> tuple[float, np.ndarray]:
        n = len(v)
        cen = v.mean(axis=0)
        y = v - cen
        g = np.zeros_like(v)
        if sign_bb is None:
            val = np.mean(y[:, a] * y[:, b])
            g[:, a] = y[:, b] / n
            g[:, b] += y[:, a] / n
        else:
            val = np.mean(y[:, a] ** 2) - np.mean(y[:, b] ** 2)
            g[:, a] = 2 * y[:, a] / n
            g[:, b] = -2 * y[:, b] / n
        return val - target, g
    return c


def symmetry_axis(v: np.ndarray) -> int | None:
    """Coordinate axis whose extent differs from the other two (None for a near-sphere)."""
    ext = np.asarray(geo.lengths(v))
    dev = [abs(ext[k] - np.mean(np.delete(ext, k))) for k in range(3)]
    k = int(np.argmax(dev))
    return None if dev[k] < 1e-3 * ext.mean() else k


def _constraints(v: np.ndarray, f: np.ndarray, nu0: float, axis: int | None) -> list[Constraint]:
    cons = [_nu_constraint(f, nu0)]
    if axis is not None:
        p, q = [k for k in range(3) if k != axis]
        for a, b, s in ((p, q, 1), (p, q, None), (axis, p, None), (axis, q, None)):
            c0 = _moment_constraint(a, b, s, 0.0)(v)[0]
            cons.append(_moment_constraint(a, b, s, c0))
    return cons


def smooth_tangentially(v: np.ndarray, f: np.ndarray, sweeps: int = 1, beta: float = 0.5) -> np.ndarray:
    """Move each vertex in its tangent plane towards the centroid of its 1-ring neighbours."""
    topo = topology(len(v), f)
    x = v.copy()
    for _ in range(sweeps):
        nrm = geo.vertex_normals(x, f)
        dx = neighbour_mean(x, topo) - x
        dx -= np.sum(dx * nrm, axis=1)[:, None] * nrm
        x += beta * dx
    return x


def smooth_on_surface(v: np.ndarray, f: np.ndarray, sweeps: int = 1, beta: float = 0.5) -> np.ndarray:
    """Tangential smoothing that keeps the shape: move towards the neighbour centroid in the
    tangent plane, then back onto the vertex's own local quartic height fit (O(h^5) shape
    change instead of O(h^2)), so smoothing does not fight the energy descent."""
    from .curvature import local_fits

    topo = topology(len(v), f)
    x = v.copy()
    for _ in range(sweeps):
        fits = local_fits(x, f)
        dx = beta * (neighbour_mean(x, topo) - x)
        u = np.sum(dx * fits.t1, axis=1)
        w = np.sum(dx * fits.t2, axis=1)
        z = fits.evaluate_height(u, w) - fits.height[:, 0]
        x = x + u[:, None] * fits.t1 + w[:, None] * fits.t2 + z[:, None] * fits.n0
    return x


class _DiagonalSolve:
    """x = b / diag(P): the preconditioner's fallback where its sparse LU fails."""

    def __init__(self, diagonal: np.ndarray) -> None:
        self.diagonal = diagonal

    def solve(self, b: np.ndarray) -> np.ndarray:
        return b / self.diagonal


def _preconditioner(v: np.ndarray, f: np.ndarray):
    """Sparse LU of P = M + C M^-1 C (M barycentric areas, C cotangent matrix); its diagonal
    where SuperLU finds a zero pivot (seen on a level-1 mesh at nu 0.9 with OpenBLAS's Zen
    kernels, where the Skylake-X ones pass: the descent only needs a positive preconditioner)."""
    M = vertex_area_weights(v, f)
    Cm = cotangent_weights(v, f)
    P = (Cm @ sp.diags(1.0 / M) @ Cm + sp.diags(M)).tocsc()
    try:
        return spla.splu(P)
    except RuntimeError:
        diagonal = P.diagonal()
        return _DiagonalSolve(np.where(np.isfinite(diagonal) & (diagonal > 0), diagonal, 1.0))


def _evaluate(cons: list[Constraint], x: np.ndarray, nrm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vals, rows = [], []
    for c in cons:
        val, g = c(x)
        vals.append(val)
        rows.append(np.sum(g * nrm, axis=1))
    return np.array(vals), np.array(rows)


def _project(cons: list[Constraint], x: np.ndarray, nrm: np.ndarray, Y: np.ndarray, iters: int = 20) -> np.ndarray | None:
    """Newton: x + nrm * (Y @ beta) with all constraints zero (Y: (N, m) directions)."""
    for _ in range(iters):
        r, J = _evaluate(cons, x, nrm)
        if np.all(np.abs(r) < 1e-14):
            return x
        try:
            beta = np.linalg.solve(J @ Y, -r)
        except np.linalg.LinAlgError:
            return None
        x = x + nrm * (Y @ beta)[:, None]
    r, _ = _evaluate(cons, x, nrm)
    return x if np.all(np.abs(r) < 1e-12) else None


def relax(vesicle: Vesicle, tol: float = 1e-4, max_iter: int = 2000, progress: bool = False,
          axisymmetric: bool = True, smooth_iters: int | None = None, return_report: bool = False):
    """Relax ``vesicle`` to the minimum of W at its own area and volume (no flow); W includes
    the area-difference energy when ``vesicle.ade`` is set (the result carries it too).

    tol: stop when the predicted relative energy decrease of a full step, |G.d|/W, drops
    below tol, or W changed by less than 0.1 tol (relative) over the last 25 iterations; max_iter: iteration cap; progress: tqdm bar; axisymmetric: keep the
    symmetry about the vesicle's distinct axis (see module doc); smooth_iters: iterations
    with tangential smoothing (default: the first 60 %% of max_iter or until near
    convergence). Returns the relaxed Vesicle, or (Vesicle, RelaxReport) with
    ``return_report=True``. Area and volume are kept to rounding.
    """
    if not tol > 0:
        raise ValueError(f"tol must be > 0, got {tol}")
    if int(max_iter) < 1:
        raise ValueError(f"max_iter must be >= 1, got {max_iter}")
    t0 = time.perf_counter()
    f = vesicle.faces
    A0, V0 = vesicle.area, vesicle.volume
    nu0 = geo.reduced_volume(A0, V0)
    x = vesicle.vertices.copy()
    energy_fn = membrane_energy_and_gradient(vesicle.ade)
    axis = symmetry_axis(x) if axisymmetric else None
    cons = _constraints(x, f, nu0, axis)
    smooth_limit = int(max_iter) if smooth_iters is None else int(smooth_iters)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=int(max_iter), desc=f"relax nu={nu0:.3f}", unit="it", leave=False)
    W, g = energy_fn(x, f)
    history = [W]
    preds: list[float] = []
    alpha = 1.0
    lu = None
    converged = False
    smoothing = True
    it = 0
    for it in range(1, int(max_iter) + 1):
        if lu is None or it % 10 == 0:
            lu = _preconditioner(x, f)
        nrm = geo.vertex_normals(x, f)
        G = np.sum(g * nrm, axis=1)
        _, J = _evaluate(cons, x, nrm)
        y = lu.solve(G)
        Y = np.column_stack([lu.solve(row) for row in J])
        lam = np.linalg.solve(J @ Y, J @ y)
        d = -(y - Y @ lam)
        slope = float(G @ d)
        pred = abs(slope) / W
        preds.append(pred)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(W8pi=f"{W / (8 * np.pi):.6f}", dec=f"{pred:.1e}", refresh=False)
        if pred < tol or (it > 40 and abs(history[-1] - history[-26]) < 0.1 * tol * W):
            # small predicted decrease, or W stagnant: converged, unless the smoothing sweeps hold W
            # above the lowest it reached (then it stopped where they balance the descent; module doc)
            converged = bool(history[-1] <= min(history) + tol * abs(W))
            break
        if it > smooth_limit:
            smoothing = False
        e = x[topology(len(x), f).j] - x[topology(len(x), f).i]
        cap = 0.1 * np.sqrt(np.min(np.einsum("ij,ij->i", e, e))) / max(np.abs(d).max(), 1e-300)
        step = min(2.0 * alpha, 1.0, cap)
        accepted = False
        while step > 1e-12:
            xt = _project(cons, x + nrm * (step * d)[:, None], nrm, Y)
            if xt is not None:
                Wt, gt = energy_fn(xt, f)
                if np.isfinite(Wt) and Wt <= W + 1e-4 * step * slope and geo.min_angle_deg(xt, f) > 2.0:
                    accepted = True
                    break
            step *= 0.5
        if not accepted:
            break
        alpha = step
        x, W, g = xt, Wt, gt
        if smoothing:
            xs = smooth_on_surface(x, f, sweeps=1, beta=SMOOTH_BETA)
            ns = geo.vertex_normals(xs, f)
            xs = _project(cons, xs, ns, np.column_stack([lu.solve(r) for r in _evaluate(cons, xs, ns)[1]]))
            if xs is not None:
                x = xs
                W, g = energy_fn(x, f)
        history.append(W)
    if bar is not None:
        bar.close()
    x = x * np.sqrt(A0 / geo.total_area(x, f))        # W and nu are scale invariant
    out = Vesicle(x, f.copy(), vesicle.ade)
    if not return_report:
        return out
    W = out.energy()
    rep = RelaxReport(
        iterations=it, energy=W, reduced_energy=W / (8 * np.pi),
        area_rel_error=abs(out.area - A0) / A0, volume_rel_error=abs(out.volume - V0) / V0,
        min_angle_deg=out.min_angle_deg(), seconds=time.perf_counter() - t0, converged=converged,
        axis=axis, history=history, predicted=preds, area_difference=out.area_difference())
    return out, rep
