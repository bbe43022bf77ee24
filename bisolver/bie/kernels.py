"""Free-space Stokes kernels in the paper's normalisation (Eq. b_i), x~ = x - x0, r = |x~|.

Stokeslet  G_ij(x, x0) = delta_ij / r + x~_i x~_j / r^3          (velocity of a point force 8 pi)
Stresslet  T_ijk(x, x0) = -6 x~_i x~_j x~_k / r^5

With these, a closed surface S satisfies (1/8 pi) int_S T_ijk n_k dA = -delta_ij for x0
inside, -delta_ij / 2 on S (principal value) and 0 outside, and int_S G_ij n_j dA = 0.
The scalar ``*_nb`` versions are numba device functions used by the operator assembly; the
array versions (numpy) serve tests and off-surface evaluation.
"""
from __future__ import annotations

import numba as nb
import numpy as np


def stokeslet(xt: np.ndarray) -> np.ndarray:
    """G for separations xt (..., 3) -> (..., 3, 3)."""
    xt = np.asarray(xt, dtype=float)
    r = np.linalg.norm(xt, axis=-1)[..., None, None]
    return np.eye(3) / r + xt[..., :, None] * xt[..., None, :] / r ** 3


def stresslet(xt: np.ndarray) -> np.ndarray:
    """T for separations xt (..., 3) -> (..., 3, 3, 3)."""
    xt = np.asarray(xt, dtype=float)
    r = np.linalg.norm(xt, axis=-1)[..., None, None, None]
    return -6.0 * xt[..., :, None, None] * xt[..., None, :, None] * xt[..., None, None, :] / r ** 5


def stresslet_dot_n(xt: np.ndarray, n: np.ndarray) -> np.ndarray:
    """T_ijk n_k for separations xt (..., 3) and normals n (..., 3) -> (..., 3, 3)."""
    xt = np.asarray(xt, dtype=float)
    r = np.linalg.norm(xt, axis=-1)
    c = -6.0 * np.einsum("...k,...k->...", xt, n) / r ** 5
    return c[..., None, None] * xt[..., :, None] * xt[..., None, :]


@nb.njit(cache=True, inline="always")
def stokeslet_nb(dx: float, dy: float, dz: float):
    """Six independent components (xx, xy, xz, yy, yz, zz) of G at separation (dx, dy, dz)."""
    r2 = dx * dx + dy * dy + dz * dz
    ir = 1.0 / np.sqrt(r2)
    ir3 = ir * ir * ir
    return (ir + dx * dx * ir3, dx * dy * ir3, dx * dz * ir3,
            ir + dy * dy * ir3, dy * dz * ir3, ir + dz * dz * ir3)


@nb.njit(cache=True, inline="always")
def stresslet_n_nb(dx: float, dy: float, dz: float, nx: float, ny: float, nz: float):
    """Six independent components of T_ijk n_k = -6 x~_i x~_j (x~.n) / r^5."""
    r2 = dx * dx + dy * dy + dz * dz
    ir = 1.0 / np.sqrt(r2)
    c = -6.0 * (dx * nx + dy * ny + dz * nz) * ir * ir * ir * ir * ir
    return (c * dx * dx, c * dx * dy, c * dx * dz, c * dy * dy, c * dy * dz, c * dz * dz)
