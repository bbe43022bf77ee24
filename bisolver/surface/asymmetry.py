"""End-bulb asymmetry of an elongated shape: the dumbbell measure beside D.

    asymmetry = (V_+ - V_-) / (V_+ + V_-),

V_+ and V_- the volumes of the two ends of the shape cut by the plane normal to its long axis
a halfway between its two extreme points along a (for a dumbbell: through the neck region,
so that the two bulbs are compared); a is the eigenvector of the largest eigenvalue of the
surface's gyration tensor sum_i A_i (x_i - c)(x_i - c)^T about the volume centroid c (vertex
areas A_i), oriented so that its largest component is positive. 0 for any shape symmetric about
that plane (spheroids, symmetric dumbbells), towards +-1 when one end holds all the volume.
The split is exact for the mesh: each triangle is clipped by the plane, and V_+ is the sum
over the clipped pieces of the signed volumes of the tetrahedra from a point of the plane,
the cut's own disc adding nothing.
"""
from __future__ import annotations

import numpy as np

from .geometry import vertex_areas


def long_axis(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(volume centroid c, unit long axis a) of the mesh (module docstring)."""
    x0, x1, x2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    vol = np.einsum("ij,ij->i", x0, np.cross(x1, x2)) / 6.0
    c = (vol[:, None] * (x0 + x1 + x2)).sum(axis=0) / (4.0 * vol.sum())
    d = v - c
    w = vertex_areas(v, f)
    gyr = (w[:, None, None] * d[:, :, None] * d[:, None, :]).sum(axis=0)
    a = np.linalg.eigh(gyr)[1][:, -1]
    k = int(np.argmax(np.abs(a)))   # orient: the largest component positive
    return c, a if a[k] > 0 else -a


def _tetra(c: np.ndarray, p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", p0 - c, np.cross(p1 - c, p2 - c)) / 6.0


def half_volumes(v: np.ndarray, f: np.ndarray, c: np.ndarray, a: np.ndarray) -> tuple[float, float]:
    """(V_+, V_-): the enclosed volume on either side of the plane through c normal to a."""
    v = np.asarray(v, dtype=float)
    s = (v - c) @ a
    side = s[f] >= 0.0                                   # (M, 3)
    total = _tetra(c, v[f[:, 0]], v[f[:, 1]], v[f[:, 2]])
    n_up = side.sum(axis=1)
    plus = float(total[n_up == 3].sum())
    for count in (1, 2):                                 # triangles the plane cuts, vectorised by kind
        q = np.flatnonzero(n_up == count)
        if not len(q):
            continue
        # rotate each triangle so that corner 0 is the odd one (alone on its side)
        odd = np.argmax(side[q] == (count == 1), axis=1)
        idx = f[q][np.arange(len(q))[:, None], (odd[:, None] + np.arange(3)) % 3]
        p0, p1, p2 = v[idx[:, 0]], v[idx[:, 1]], v[idx[:, 2]]
        s0, s1, s2 = s[idx[:, 0]], s[idx[:, 1]], s[idx[:, 2]]
        m1 = p0 + (s0 / (s0 - s1))[:, None] * (p1 - p0)   # the cut points on edges 0-1 and 0-2
        m2 = p0 + (s0 / (s0 - s2))[:, None] * (p2 - p0)
        if count == 1:                                   # corner 0 alone above: the triangle (p0, m1, m2)
            plus += float(_tetra(c, p0, m1, m2).sum())
        else:                                            # corner 0 alone below: the quad (m1, p1, p2, m2)
            plus += float((_tetra(c, m1, p1, p2) + _tetra(c, m1, p2, m2)).sum())
    return plus, float(total.sum()) - plus


def end_asymmetry(v: np.ndarray, f: np.ndarray) -> float:
    """(V_+ - V_-) / (V_+ + V_-) of the two ends along the long axis (module docstring)."""
    v = np.asarray(v, dtype=float)
    c, a = long_axis(v, np.asarray(f))
    s = (v - c) @ a
    mid = c + 0.5 * (s.max() + s.min()) * a
    vp, vm = half_volumes(v, f, mid, a)
    return (vp - vm) / (vp + vm)
