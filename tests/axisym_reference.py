"""Independent reference: axisymmetric, up-down symmetric equilibrium vesicles.

Knows nothing of meshes. The generating curve (r(s), z(s)), s in [0, L] from pole to pole,
is parameterised by its tangent angle, (dr/ds, dz/ds) = (cos psi, -sin psi), with
    psi(u) = pi u + sum_k a_k sin(2 pi k u),  u = s / L,
so psi(0) = 0, psi(1) = pi and psi(1 - u) = pi - psi(u): the shape is symmetric about its
equator and r(L) = 0 closes it for any coefficients. Principal curvatures c1 = psi'(s),
c2 = sin(psi)/r; A = 2 pi int r ds, V = pi int r^2 sin(psi) ds,
W = (kappa/2) int (c1 + c2)^2 2 pi r ds (kappa = 1). r(u) is integrated exactly from a
Chebyshev interpolant of cos(psi); the integrals use Gauss-Legendre nodes (no endpoints).
W is minimised at A = 4 pi and V = nu 4 pi / 3 with SLSQP. a_1 > 0: prolate (long axis the
symmetry axis), a_1 < 0: oblate.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import chebyshev as ch
from scipy.optimize import minimize

N_MODES = 16
N_QUAD = 160
CHEB_DEG = 96


@dataclass(frozen=True)
class AxisymShape:
    nu: float
    shape: str
    energy: float          # W in units of kappa
    axis_length: float     # extent along the symmetry axis, max z - min z
    diameter: float        # extent across it, 2 max r (a prolate's bulbs, not its waist)
    area: float
    volume: float
    success: bool

    @property
    def reduced_energy(self) -> float:
        return self.energy / (8 * np.pi)

    def lengths(self) -> tuple[float, float, float]:
        """(lx, ly, lz) in the vesicle convention: prolate along x, oblate about z."""
        if self.shape == "prolate":
            return self.axis_length, self.diameter, self.diameter
        return self.diameter, self.diameter, self.axis_length


_UQ, _WQ = np.polynomial.legendre.leggauss(N_QUAD)
_UQ = 0.5 * (_UQ + 1.0)
_WQ = 0.5 * _WQ
_UC = 0.5 * (np.cos(np.pi * (np.arange(CHEB_DEG + 1) + 0.5) / (CHEB_DEG + 1)) + 1.0)  # Chebyshev nodes in [0, 1]


def _integration_operator(u_out: np.ndarray) -> np.ndarray:
    """Matrix Q with (Q g)(u) = int_0^u g of the Chebyshev interpolant of g sampled at _UC."""
    eye = np.eye(CHEB_DEG + 1)
    cols = []
    for j in range(CHEB_DEG + 1):
        coef = ch.chebfit(2 * _UC - 1, eye[j], CHEB_DEG)
        cols.append(0.5 * ch.chebval(2 * u_out - 1, ch.chebint(coef, lbnd=-1)))
    return np.array(cols).T


_Q = _integration_operator(np.r_[_UQ, 0.5])   # rows: quadrature nodes, then the equator
_UF = np.linspace(0.0, 1.0, 801)
_QF = _integration_operator(_UF)               # fine grid for the extents


def extents(p: np.ndarray) -> tuple[float, float]:
    """(max z - min z, 2 max r) of the generating curve: the shape's extents."""
    L, a = p[0], p[1:]
    psi_c = _psi(a, "cheb")[0]
    r = L * (_QF @ np.cos(psi_c))
    z = -L * (_QF @ np.sin(psi_c))
    return float(z.max() - z.min()), float(2 * r.max())


@lru_cache(maxsize=None)
def _basis(grid: str, n_modes: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u = {"cheb": _UC, "quad": _UQ}[grid]
    k = np.arange(1, n_modes + 1)
    arg = 2 * np.pi * np.outer(u, k)
    return u, np.sin(arg), np.cos(arg) * (2 * np.pi * k)


def _psi(a: np.ndarray, grid: str) -> tuple[np.ndarray, np.ndarray]:
    """psi and dpsi/du on a fixed grid ("cheb" or "quad")."""
    u, S, C = _basis(grid, len(a))
    return np.pi * u + S @ a, np.pi + C @ a


_LAST: dict = {}


def measures(p: np.ndarray) -> tuple[float, float, float, float, float]:
    """(A, V, W, pole distance, equator diameter) for parameters p = (L, a_1..a_K)."""
    key = p.tobytes()
    if _LAST.get("key") != key:
        _LAST["key"], _LAST["val"] = key, _measures(p)
    return _LAST["val"]


def _measures(p: np.ndarray) -> tuple[float, float, float, float, float]:
    L, a = p[0], p[1:]
    rr = L * (_Q @ np.cos(_psi(a, "cheb")[0]))
    r, r_eq = rr[:-1], rr[-1]
    psi, dpsi = _psi(a, "quad")
    ds = L * _WQ
    A = 2 * np.pi * np.sum(r * ds)
    V = np.pi * np.sum(r * r * np.sin(psi) * ds)
    c1 = dpsi / L
    c2 = np.sin(psi) / r
    W = np.pi * np.sum((c1 + c2) ** 2 * r * ds)
    axis_len = L * np.sum(np.sin(psi) * _WQ)
    diam = 2 * r_eq
    return A, V, W, axis_len, diam


_SUB = slice(0, N_QUAD, 5)   # positivity of r checked on every 5th node


def _radii(p: np.ndarray) -> np.ndarray:
    return _Q[:-1][_SUB] @ np.cos(_psi(p[1:], "cheb")[0])


def _solve(nu: float, shape: str, p0: np.ndarray) -> tuple[np.ndarray, bool]:
    V0 = nu * 4 * np.pi / 3
    cons = [{"type": "eq", "fun": lambda p: measures(p)[0] / (4 * np.pi) - 1.0},
            {"type": "eq", "fun": lambda p: measures(p)[1] / V0 - 1.0},
            {"type": "ineq", "fun": lambda p: _radii(p) / _UQ[_SUB] / (1 - _UQ[_SUB])}]   # r > 0
    res = minimize(lambda p: measures(p)[2] / (8 * np.pi), p0, method="SLSQP", constraints=cons,
                   bounds=[(0.5, 10.0)] + [(-2.0, 2.0)] * (len(p0) - 1), options={"ftol": 1e-10, "maxiter": 1000})
    return res.x, bool(res.success)


@lru_cache(maxsize=None)
def _branch_point(nu: float, shape: str, n_modes: int) -> tuple[tuple[float, ...], bool]:
    """Continuation in nu from 0.97 down (steps of at most 0.05): robust on the oblate branch.
    More than N_MODES modes start from the N_MODES solution (padded with zeros): SLSQP from the
    plain start diverged for 20 modes (nu 0.9 oblate, energy ~1e4) on one machine."""
    if n_modes > N_MODES:
        base = np.array(_branch_point(nu, shape, N_MODES)[0])
        p, ok = _solve(nu, shape, np.r_[base, np.zeros(n_modes - N_MODES)])
        return tuple(p), ok
    if nu >= 0.97:
        a0 = np.zeros(n_modes)
        a0[0] = 0.05 * (1 if shape == "prolate" else -1)
        p0 = np.r_[np.pi, a0]
    else:
        prev = max(round(nu + 0.05, 10), 0.97) if nu + 0.05 > 0.97 else round(nu + 0.05, 10)
        p0 = np.array(_branch_point(prev, shape, n_modes)[0])
    p, ok = _solve(nu, shape, p0)
    return tuple(p), ok


def equilibrium(nu: float, shape: str, n_modes: int = N_MODES) -> AxisymShape:
    """Minimum-energy up-down symmetric axisymmetric shape with A = 4 pi and reduced volume nu."""
    if shape not in ("prolate", "oblate"):
        raise ValueError(f"shape must be 'prolate' or 'oblate', got {shape!r}")
    p, ok = _branch_point(float(nu), shape, n_modes)
    A, V, W, _, _ = measures(np.array(p))
    ax, d = extents(np.array(p))
    V0 = nu * 4 * np.pi / 3
    ok = ok and abs(A / (4 * np.pi) - 1) < 1e-8 and abs(V / V0 - 1) < 1e-8 and (ax > d) == (shape == "prolate")
    return AxisymShape(nu, shape, W, ax, d, A, V, ok)
