"""Sparse operators of the inextensible membrane at one shape: divergence, tension, bending.

Traction jump (PHYSICS.md):  [[f]] = f_b + f_t,  f_t = T sigma = 2 H sigma n - grad_s sigma,
units kappa/a^3 (sigma in kappa/a^2). Discretely T = W^-1 div^T W (W: vertex areas), the exact
adjoint of the divergence, which approximates 2 H sigma n - grad_s sigma to O(h) and makes the
tension do no work on admissible velocities. The semi-implicit bending operator is
B u = n Delta_s(n . Delta_s (u_n n)), u_n = u . n (``membrane_solver``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..surface.differential_operators import div_grad_adjoint, gradient_and_laplacian, surface_pattern
from ..surface.geometry import area_volume_and_gradients
from ..surface.mesh_quality import guarded_curvature


@dataclass
class MembraneOperators:
    """Sparse surface operators at one shape (N vertices; vectors flattened as 3 i + d)."""

    normals: np.ndarray      # (N, 3) outward unit normals
    H: np.ndarray            # (N,) mean curvature, +1 on the unit sphere
    weights: np.ndarray      # (N,) vertex areas (quadrature weights)
    div: sp.csr_matrix       # (N, 3N): div_s u
    T: sp.csr_matrix         # (3N, N): sigma -> 2 H sigma n - grad_s sigma
    Nm: sp.csr_matrix        # (3N, N): w -> w n
    V: sp.csr_matrix         # (N, 3N): u -> Delta_s(n . Delta_s ((u . n) n))
    grad: sp.csr_matrix      # (3N, N): sigma -> grad_s sigma
    flux: np.ndarray         # (3N,): q with q . u = dV/dt of the polyhedron when its vertices move as ``volume_flux`` says
    fit: object              # curvature.FittedCurvature of this shape (H, K, n, Delta_s H)
    lap: sp.csr_matrix       # (N, N): Delta_s
    n_lap: sp.csr_matrix     # (N, 3N): u -> n . Delta_s ((u . n) n)   (V = lap @ n_lap)


def membrane_operators(v: np.ndarray, f: np.ndarray, tension_operator: str = "adjoint",
                       fit_ridge: float = 0.0, volume_flux: str = "material") -> MembraneOperators:
    """Build the tension/bending operators at the shape (v, f).

    tension_operator: "adjoint" (default, T = W^-1 div^T W, energy-consistent) or "pointwise"
    (T sigma = 2 H sigma n - grad_s sigma with fitted H and n). fit_ridge: stabilisation of
    the curvature fits (``curvature.fitted_curvature``; 0 = plain fits). volume_flux: how the
    vertices move with the velocity u, which fixes the volume row q of the bordered solve:
    "material" (X += dt u: q = dV/dX, the polyhedron's exact volume gradient) or "normal"
    (X += dt (u . n) n: q_i = (dV/dX_i . n_i) n_i).
    """
    if tension_operator not in ("adjoint", "pointwise"):
        raise ValueError(f"tension_operator must be 'adjoint' or 'pointwise', got {tension_operator!r}")
    if volume_flux not in ("material", "normal"):
        raise ValueError(f"volume_flux must be 'material' or 'normal', got {volume_flux!r}")
    N = len(v)
    f = np.ascontiguousarray(f, dtype=np.int64)
    fit, _ = guarded_curvature(v, f, ridge=fit_ridge)   # 1-ring fallback where the 2-ring fit folds over
    n, H = fit.normals, fit.H
    pat = surface_pattern(N, f)   # the sparsity patterns of this triangulation, found once per mesh
    Gx, Gy, Gz, Lap, w = gradient_and_laplacian(v, f, pat)
    # w: barycentric vertex areas, so that sum_i w_i (div u)_i is exactly the area rate
    # div (N, 3N): column 3 j + d from G_d; grad (3N, N): row 3 i + d from G_d;
    # T = W^-1 div^T W, the exact discrete adjoint of div, so the tension does no work on
    # any velocity that satisfies the constraint (<T sigma, u>_W = <sigma, div u>_W)
    div, grad, T = div_grad_adjoint((Gx, Gy, Gz), w, pat)
    Nm = sp.csr_matrix((n.reshape(-1), np.repeat(np.arange(N), 3), np.arange(3 * N + 1)), shape=(3 * N, N))
    if tension_operator == "pointwise":
        T = (Nm @ sp.diags(2.0 * H) - grad).tocsr()
    # only the normal part of u moves the shape, so B acts on (u . n) n:
    # (n . Delta_s((u . n) n))_i = sum_j Lap_ij (n_i . n_j) (u_j . n_j), n_lap[i, 3 j + d] = Lap_ij (n_i . n_j) n_j[d]
    cols = Lap.indices
    nn = np.einsum("kd,kd->k", n[pat.c_rows], n[cols])
    n_lap = sp.csr_matrix((((Lap.data * nn)[:, None] * n[cols]).reshape(-1), (3 * cols[:, None] + np.arange(3)).reshape(-1),
                           3 * Lap.indptr), shape=(N, 3 * N))
    V = (Lap @ n_lap).tocsr()
    _, _, _, gV = area_volume_and_gradients(v, f)
    # the fitted normals are not the polyhedron's: with X += dt u the tangential part of u
    # changes the volume at first order unless q is the full gradient (docs/solver.md)
    flux = (gV if volume_flux == "material" else np.einsum("ij,ij->i", gV, n)[:, None] * n).reshape(-1)
    return MembraneOperators(n, H, w, div, T, Nm, V, grad, flux, fit, Lap, n_lap)


def tension_traction(ops: MembraneOperators, sigma: np.ndarray) -> np.ndarray:
    """f_t = 2 H sigma n - grad_s sigma, (N, 3)."""
    return (ops.T @ np.asarray(sigma, dtype=float)).reshape(-1, 3)
