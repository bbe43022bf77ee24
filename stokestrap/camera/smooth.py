"""Smooth a coarse closed mesh before rendering: point-normal (PN) midpoint subdivision.

The solver's mesh is a faceted sample of a smooth membrane; its flat triangles lie inside the
surface by the chord sag h^2/(8 rho) (0.15 um for 2 um triangles at a 4 um tip radius, enough to
shorten lx by 0.3 um). Each edge (p0, p1) with unit vertex normals n0, n1 gets the midpoint of
the cubic Hermite curve tangent to both tangent planes (Vlachos et al. 2001, PN triangles):
    m = (p0 + p1)/2 - ((p1 - p0).n0 n0 + (p0 - p1).n1 n1) / 8,
exact to second order (on a sphere it restores the sag), and every triangle splits into four.
Vertex normals are area-weighted face normals. Topology (edges, new faces) is cached per
face array.
"""
from __future__ import annotations

import numpy as np

_TOPO: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}


def _topology(f: np.ndarray, n_vertices: int):
    key = (n_vertices, f.shape, hash(f.tobytes()))
    hit = _TOPO.get(key)
    if hit is not None:
        return hit
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edges, inv = np.unique(e, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    m = len(f)
    a, b, c = n_vertices + inv[:m], n_vertices + inv[m:2 * m], n_vertices + inv[2 * m:]
    new_f = np.concatenate([np.stack([f[:, 0], a, c], 1), np.stack([f[:, 1], b, a], 1),
                            np.stack([f[:, 2], c, b], 1), np.stack([a, b, c], 1)]).astype(np.int64)
    if len(_TOPO) > 32:
        _TOPO.clear()
    _TOPO[key] = (edges, new_f, inv)
    return edges, new_f, inv


def vertex_normals(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Unit area-weighted vertex normals (outward for outward-oriented faces)."""
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    idx = f.ravel()
    w = np.repeat(fn, 3, axis=0)
    n = np.column_stack([np.bincount(idx, weights=w[:, k], minlength=len(v)) for k in range(3)])
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def pn_subdivide(v: np.ndarray, f: np.ndarray, levels: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces after ``levels`` PN midpoint subdivisions (4**levels times the faces)."""
    for _ in range(levels):
        n = vertex_normals(v, f)
        edges, new_f, _ = _topology(f, len(v))
        p0, p1 = v[edges[:, 0]], v[edges[:, 1]]
        n0, n1 = n[edges[:, 0]], n[edges[:, 1]]
        d = p1 - p0
        mid = 0.5 * (p0 + p1) - ((d * n0).sum(1)[:, None] * n0 - (d * n1).sum(1)[:, None] * n1) / 8.0
        v, f = np.vstack([v, mid]), new_f
    return v, f
