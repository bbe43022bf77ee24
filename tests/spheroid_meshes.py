"""Helpers shared by the surface tests: spheroid meshes and observed orders of convergence."""
from __future__ import annotations

import numpy as np

from bisolver.surface.mesh import icosphere


def spheroid_mesh(level: int, a: float, c: float, axis: int = 2):
    """Icosphere vertices mapped affinely onto the spheroid (vertices lie exactly on it)."""
    v, f = icosphere(level)
    s = np.full(3, a)
    s[axis] = c
    return v * s, f


def order(errors) -> np.ndarray:
    """Observed orders log2(e_k / e_{k+1}) over successive levels (each level halves h)."""
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])
