"""Guards that keep a time step from producing garbage on an under-resolved mesh.

* ``guarded_curvature``: the 2-ring quartic height fit (``curvature.fitted_curvature``)
  assumes the surface is a single-valued graph over the 2-ring in the frame of the
  area-weighted normal n0. Where the surface turns by ~90 degrees within the 2-ring (a tip
  or dimple whose radius of curvature is below the 2-ring radius, ~2 h) the fit is
  meaningless: its normal leaves n0 by 50-80 degrees, H jumps, and the normal motion along
  that normal folds the mesh (the measured cause of the strong-LAOE breakdown, docs/solver.md).
  At such vertices (and the 2-ring around them, whose Delta_s H used the bad H) the
  1-ring quadratic fit is used instead: less accurate (O(h) instead of O(h^2)) but local.
  The switch is a blend, continuous in the deviation (weight 0 below FIT_BLEND_START times
  the tolerance, 1 above it): a hard switch made the bending force jump whenever a vertex
  crossed the tolerance, and the error control then cut dt to ~4e-4 (measured: a relaxed
  nu = 0.8 vesicle at level 2, no flow, its fallback set toggling between 4 and 8 vertices
  with |u_n| jumping by 0.67 between steps).
(The checks that reject a tangled step are ``dynamics.mesh_motion``'s.)
"""
from __future__ import annotations

import numpy as np

from .curvature import FittedCurvature, fitted_curvature, k_ring
from .geometry import vertex_normals

#: fitted normal vs area-weighted normal (degrees) above which the 2-ring fit is rejected
FIT_NORMAL_TOLERANCE_DEG = 25.0
#: deviation (as a fraction of the tolerance) from which the 1-ring fit is blended in
FIT_BLEND_START = 0.6


def fit_normal_deviation_deg(v: np.ndarray, f: np.ndarray, fit: FittedCurvature) -> np.ndarray:
    """Angle (degrees, (N,)) between each fitted normal and the area-weighted vertex normal."""
    c = np.einsum("ij,ij->i", fit.normals, vertex_normals(v, f))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def guarded_curvature(v: np.ndarray, f: np.ndarray, tolerance_deg: float = FIT_NORMAL_TOLERANCE_DEG,
                      ridge: float = 0.0) -> tuple[FittedCurvature, int]:
    """Curvature fits with the 1-ring quadratic fallback where the 2-ring fit is invalid.

    Per vertex the fallback weight is b = clip((dev - a tol) / ((1 - a) tol), 0, 1) of the
    fit-normal deviation dev (a = FIT_BLEND_START); a vertex takes the largest b in its
    2-ring (its Delta_s H used those fits) and gets (1 - b) * 2-ring fit + b * 1-ring fit.
    ``ridge``: the 2-ring fit's stabilisation (``curvature.fitted_curvature``).
    Returns (fit, number of vertices whose 2-ring fit deviates by more than tolerance_deg)."""
    if not 0 < tolerance_deg <= 180:
        raise ValueError(f"tolerance_deg must be in (0, 180], got {tolerance_deg}")
    fit = fitted_curvature(v, f, ridge=ridge)
    dev = fit_normal_deviation_deg(v, f, fit)
    start = FIT_BLEND_START * tolerance_deg
    nbad = int((dev > tolerance_deg).sum())
    if not np.any(dev > start):
        return fit, 0
    b = np.clip((dev - start) / (tolerance_deg - start), 0.0, 1.0)
    idx, mask = k_ring(len(v), f, 2)
    w = np.where(mask, b[idx], 0.0).max(axis=1)    # the 2-ring is symmetric: i sees every j that sees i
    near = w > 0
    local = fitted_curvature(v, f, degree=2, rings=1)
    H, K, n, lap = fit.H.copy(), fit.K.copy(), fit.normals.copy(), fit.laplacian_H.copy()
    wn = w[near]
    H[near] = (1 - wn) * H[near] + wn * local.H[near]
    K[near] = (1 - wn) * K[near] + wn * local.K[near]
    lap[near] = (1 - wn) * lap[near] + wn * local.laplacian_H[near]
    nb = (1 - wn)[:, None] * n[near] + wn[:, None] * local.normals[near]
    n[near] = nb / np.linalg.norm(nb, axis=1)[:, None]
    return FittedCurvature(H=H, K=K, normals=n, laplacian_H=lap), nbad
