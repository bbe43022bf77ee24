"""Dilute-suspension rheology from the stresslet (paper, Stress response section).

Planar Trouton ratio eta_E / eta = 4 + phi N1 (phi: volume fraction of vesicles); a rigid
sphere (and an inextensible spherical vesicle) has S = 5E/Ca, so N1 = 10 Ca_x/Ca and
N2 = -5 Ca_x/Ca.
"""
from __future__ import annotations

import numpy as np


def trouton_ratio(N1: np.ndarray, phi: float) -> np.ndarray:
    """Planar Trouton ratio 4 + phi N1 for volume fraction phi in [0, 1)."""
    if not 0 <= phi < 1:
        raise ValueError(f"phi must be a volume fraction in [0, 1), got {phi}")
    return 4.0 + phi * np.asarray(N1, float)


def rigid_sphere_normal_stresses(Ca_x: np.ndarray, Ca: float) -> tuple[np.ndarray, np.ndarray]:
    """(N1, N2) of a rigid sphere in planar extension: 10 Ca_x/Ca and -5 Ca_x/Ca."""
    r = np.asarray(Ca_x, float) / Ca
    return 10.0 * r, -5.0 * r
