"""Quadrature on flat triangles: regular rules, subdivided rules for near-singular
integrands, and the Duffy (collapsed square) rule for a 1/r singularity at a vertex.

A rule is ``(bary (q, 3), w (q,))``: points in barycentric coordinates and weights that sum
to 1, so that  int_T g dA  ~  area(T) * sum_q w_q g(x_q).

Duffy rule: with the singular point at vertex 0, x(s, t) = p0 + s (p1 - p0) + s t (p2 - p1),
(s, t) in [0, 1]^2 and dA = 2 area s ds dt. The factor s cancels the 1/r of the Stokeslet,
so tensor Gauss-Legendre converges spectrally (tested in tests/test_quadrature.py).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

Rule = tuple[np.ndarray, np.ndarray]


def _perm3(a: float, b: float) -> np.ndarray:
    """The three points (a, a, b) permuted."""
    return np.array([[a, a, b], [a, b, a], [b, a, a]])


@lru_cache(maxsize=None)
def _strang_fix_3() -> Rule:
    """3-point rule, exact for polynomials of degree 2."""
    return _perm3(1.0 / 6.0, 2.0 / 3.0), np.full(3, 1.0 / 3.0)


@lru_cache(maxsize=None)
def _radon_7() -> Rule:
    """Radon's 7-point rule, exact for polynomials of degree 5."""
    s = np.sqrt(15.0)
    a, b = (6.0 - s) / 21.0, (6.0 + s) / 21.0
    bary = np.vstack([[1.0 / 3.0] * 3, _perm3(a, 1.0 - 2.0 * a), _perm3(b, 1.0 - 2.0 * b)])
    w = np.concatenate([[9.0 / 40.0], np.full(3, (155.0 - s) / 1200.0), np.full(3, (155.0 + s) / 1200.0)])
    return bary, w


def triangle_rule(degree: int) -> Rule:
    """Regular rule exact to ``degree`` (1: centroid, 2: 3 points, 5: 7 points)."""
    if degree <= 1:
        return np.array([[1.0 / 3.0] * 3]), np.ones(1)
    if degree == 2:
        b, w = _strang_fix_3()
    elif degree <= 5:
        b, w = _radon_7()
    else:
        raise ValueError(f"degree must be in 1..5, got {degree}")
    return b.copy(), w.copy()


def subdivided_rule(levels: int, degree: int = 5) -> Rule:
    """The ``degree`` rule applied on each of the 4**levels sub-triangles (midpoint splits)."""
    if levels < 0:
        raise ValueError(f"levels must be >= 0, got {levels}")
    tris = [np.eye(3)]  # each sub-triangle as its 3 corners in barycentric coordinates
    for _ in range(levels):
        new = []
        for c in tris:
            m01, m12, m20 = (c[0] + c[1]) / 2, (c[1] + c[2]) / 2, (c[2] + c[0]) / 2
            new += [np.array([c[0], m01, m20]), np.array([m01, c[1], m12]),
                    np.array([m20, m12, c[2]]), np.array([m01, m12, m20])]
        tris = new
    b0, w0 = triangle_rule(degree)
    bary = np.vstack([b0 @ c for c in tris])
    w = np.concatenate([w0 / len(tris)] * len(tris))
    return bary, w


def gauss_legendre_01(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss-Legendre nodes and weights on [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def duffy_rule(n: int) -> Rule:
    """Rule for an integrand with a 1/r singularity at vertex 0 (n x n Gauss points)."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    s, ws = gauss_legendre_01(n)
    t, wt = gauss_legendre_01(n)
    S, T = np.meshgrid(s, t, indexing="ij")
    W = 2.0 * S * ws[:, None] * wt[None, :]
    bary = np.stack([1.0 - S, S * (1.0 - T), S * T], axis=-1).reshape(-1, 3)
    return bary, W.reshape(-1)


def integrate(g, tri: np.ndarray, rule: Rule) -> np.ndarray:
    """int_T g(x) dA for a vectorised g(points (q, 3)) and corners tri (3, 3)."""
    bary, w = rule
    pts = bary @ tri
    area = 0.5 * np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0]))
    vals = np.asarray(g(pts))
    return area * np.tensordot(w, vals, axes=(0, 0))
