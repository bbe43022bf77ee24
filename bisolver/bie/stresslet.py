"""Particle stresslet of a vesicle (paper, Stress response; Pozrikidis 1992):

    S~_ij = int 1/2 ([[f_i]] x_j + [[f_j]] x_i) dA - (1 - lam) int (u_i n_j + u_j n_i) dA,

in solver units (traction kappa/a^3, velocity kappa/(mu a^2)), with x measured from the area
centroid (the traction jump of a force-free vesicle integrates to zero, so the origin does not
matter up to discretisation error). The coefficient is S_ij = S~_ij / (Ca V); N1 = S_xx - S_yy,
N2 = S_yy - S_zz. A rigid sphere (and an inextensible vesicle with no excess area) gives
S = 5 E / Ca.
"""
from __future__ import annotations

import numpy as np

from ..surface.geometry import area_centroid


def stresslet_tensor(vertices: np.ndarray, weights: np.ndarray, traction: np.ndarray, velocity: np.ndarray,
                     normals: np.ndarray, lam: float) -> np.ndarray:
    """S~ (3, 3) from vertex values and the vertex quadrature weights (areas)."""
    w = np.asarray(weights, dtype=float)[:, None]
    x = vertices - area_centroid(vertices, weights)
    ft = (w * traction).T @ x
    un = (w * velocity).T @ normals
    return 0.5 * (ft + ft.T) - (1.0 - lam) * (un + un.T)


def stresslet_coefficient(S_tilde: np.ndarray, Ca: float, volume: float) -> np.ndarray:
    """S = S~ / (Ca V)."""
    if not (np.isfinite(Ca) and Ca > 0):
        raise ValueError(f"Ca must be a positive number to normalise the stresslet, got {Ca}")
    return np.asarray(S_tilde) / (Ca * volume)


def normal_stress_differences(S: np.ndarray) -> tuple[float, float]:
    """(N1, N2) = (S_xx - S_yy, S_yy - S_zz)."""
    return float(S[0, 0] - S[1, 1]), float(S[1, 1] - S[2, 2])
