"""Extents lx, ly, lz of the smooth surface a mesh samples, from local quadratic fits.

The extent along axis a is max x_a - min x_a over the *surface*. The mesh's extreme vertex
lies within about half an edge h of the true extreme point, so max over vertices undershoots
by kappa d^2 / 2 = O(h^2) (kappa: curvature at the tip, d: vertex-to-tip distance). Near the
extreme vertex i the surface is a graph over the plane normal to e_a; the quadratic

    s x_a - s x_a,i = q(y, z) = g . p + p^T Hq p / 2,   p = (x_b - x_b,i, x_c - x_c,i),

fitted by least squares to the 2-ring of i through the vertex itself (c0 = 0; s = +1 at the
maximum, -1 at the minimum), has its maximum at p* = -Hq^{-1} g, and the end of the extent is
s x_a,i + q(p*). Measured on randomly rotated ellipsoids (20 orientations, semi-axes 1.6, 0.9,
0.7; tests/test_extents.py): the largest error of D = (lx - ly)/(lx + ly) falls from 1.5e-3
(vertices) to 7.4e-5 (fits) at level 3 and from 2.8e-4 to 3.6e-6 at level 4 (observed
orders 2.4 and 4.4); a vertex on the tip of a sphere keeps its exact value. Where the fit is
not a strict maximum (a flat or rim-shaped extreme: Hq not negative definite), where p*
leaves the stencil, or where the quadratic misses a stencil point by more than
FIT_RESIDUAL_MAX times the stencil radius (an unresolved, conical tip: on a level-2 run at
Ca = 6 one such fit added 0.2 to lx, 0.07 to D), the vertex value is kept. Lengths in the
units of the vertices.
"""
from __future__ import annotations

import numpy as np

from .curvature import k_ring

FIT_RINGS = 2
FIT_RESIDUAL_MAX = 0.03   # 0.01-0.02 also reject fits at level-2 ellipsoid tips; 0.05 keeps 0.02 D errors


def _end(v: np.ndarray, idx: np.ndarray, mask: np.ndarray, axis: int, sign: float) -> float:
    """sign * (end of the extent along ``axis``): the extreme vertex value plus the fitted overshoot."""
    i = int(np.argmax(sign * v[:, axis]))
    b, c = [k for k in range(3) if k != axis]
    p = v[idx[i][mask[i]]] - v[i]
    y, z = p[:, b], p[:, c]
    X = np.column_stack([y, z, 0.5 * y * y, y * z, 0.5 * z * z])
    coef, *_ = np.linalg.lstsq(X, sign * p[:, axis], rcond=None)   # through the vertex: q(0) = 0
    g = coef[0:2]
    Hq = np.array([[coef[2], coef[3]], [coef[3], coef[4]]])
    tip = sign * v[i, axis]
    if not (Hq[0, 0] < 0 and np.linalg.det(Hq) > 0):
        return float(tip)
    radius2 = np.max(y * y + z * z)
    ps = -np.linalg.solve(Hq, g)
    if ps @ ps > radius2 or np.abs(X @ coef - sign * p[:, axis]).max() > FIT_RESIDUAL_MAX * np.sqrt(radius2):
        return float(tip)
    return float(tip + max(0.0, float(g @ ps + 0.5 * ps @ Hq @ ps)))


def surface_lengths(v: np.ndarray, f: np.ndarray) -> tuple[float, float, float]:
    """(lx, ly, lz) of the surface sampled by the mesh (v (N, 3), f (M, 3)); see module doc."""
    v = np.asarray(v, dtype=float)
    idx, mask = k_ring(len(v), f, FIT_RINGS)
    lx, ly, lz = (_end(v, idx, mask, a, 1.0) + _end(v, idx, mask, a, -1.0) for a in range(3))
    return lx, ly, lz

