"""Triangle meshes of closed surfaces: the subdivided icosahedron and its topology.

The vesicle surface is a closed, genus-0 triangle mesh with outward orientation
(counter-clockwise vertex order seen from outside, so (x1-x0) x (x2-x0) points out).
An icosahedron subdivided ``level`` times has 10*4**level + 2 vertices and
20*4**level triangles (level 3: 642 vertices, 1280 triangles; level 4: 2562, 5120).
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np

MAX_LEVEL = 6
_MAX_CACHED_MESHES = 32


def per_triangulation(cache: dict, n_vertices: int, faces: np.ndarray, build):
    """``build(faces)`` for this triangulation, cached in ``cache`` on (N, the face array's
    contents): the faces never change during a run, so data that depends on them only is
    built once (the cache is emptied when it holds more than 32 meshes)."""
    f = np.ascontiguousarray(faces, dtype=np.int64)
    key = (n_vertices, f.shape, hash(f.tobytes()))
    hit = cache.get(key)
    if hit is None:
        hit = build(f)
        if len(cache) > _MAX_CACHED_MESHES:
            cache.clear()
        cache[key] = hit
    return hit


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """Unit icosahedron: 12 vertices on the unit sphere, 20 outward triangles."""
    p = (1.0 + 5.0 ** 0.5) / 2.0
    v = np.array(
        [[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0],
         [0, -1, p], [0, 1, p], [0, -1, -p], [0, 1, -p],
         [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], dtype=float)
    v /= np.linalg.norm(v, axis=1)[:, None]
    f = np.array(
        [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11],
         [1, 5, 9], [5, 11, 4], [11, 10, 2], [10, 7, 6], [7, 1, 8],
         [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8], [3, 8, 9],
         [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]], dtype=np.int64)
    return v, f


def _subdivide(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split every triangle into four at its edge midpoints, projected to the unit sphere."""
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    edges, inv = np.unique(e, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    mid = v[edges[:, 0]] + v[edges[:, 1]]
    mid /= np.linalg.norm(mid, axis=1)[:, None]
    nv = len(v)
    m = nf = len(f)
    a = nv + inv[:m]          # midpoint of edge (0,1)
    b = nv + inv[m:2 * m]     # midpoint of edge (1,2)
    c = nv + inv[2 * m:]      # midpoint of edge (2,0)
    del nf
    new_f = np.concatenate([
        np.stack([f[:, 0], a, c], axis=1),
        np.stack([f[:, 1], b, a], axis=1),
        np.stack([f[:, 2], c, b], axis=1),
        np.stack([a, b, c], axis=1)])
    return np.vstack([v, mid]), new_f


@lru_cache(maxsize=None)
def _icosphere_cached(level: int) -> tuple[np.ndarray, np.ndarray]:
    v, f = _icosahedron()
    for _ in range(level):
        v, f = _subdivide(v, f)
    v.setflags(write=False)
    f.setflags(write=False)
    return v, f


def icosphere(level: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit sphere mesh from an icosahedron subdivided ``level`` times.

    Returns copies ``(vertices (N, 3) float64, faces (M, 3) int64)`` with outward
    orientation. ``level`` must be an integer in 0..MAX_LEVEL.
    """
    if isinstance(level, bool) or not isinstance(level, (int, np.integer)):
        raise TypeError(f"level must be an integer in 0..{MAX_LEVEL}, got {level!r}")
    if not 0 <= int(level) <= MAX_LEVEL:
        raise ValueError(f"level must be in 0..{MAX_LEVEL}, got {level}")
    v, f = _icosphere_cached(int(level))
    return v.copy(), f.copy()


def edges_of(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (E, 2), sorted so that edges[:, 0] < edges[:, 1], in lexicographic
    order (the order of np.unique(..., axis=0), found 7x faster as one integer key per edge)."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    if len(e) == 0:
        return e
    n = int(e.max()) + 1
    key = np.unique(e[:, 0].astype(np.int64) * n + e[:, 1])
    return np.stack([key // n, key % n], axis=1).astype(e.dtype, copy=False)


def euler_characteristic(n_vertices: int, faces: np.ndarray) -> int:
    """V - E + F (2 for a closed genus-0 surface)."""
    return int(n_vertices - len(edges_of(faces)) + len(faces))


def vertex_neighbours(n_vertices: int, faces: np.ndarray) -> list[np.ndarray]:
    """For each vertex, the indices of the vertices sharing an edge with it."""
    e = edges_of(faces)
    nb: list[list[int]] = [[] for _ in range(n_vertices)]
    for i, j in e:
        nb[i].append(j)
        nb[j].append(i)
    return [np.array(x, dtype=np.int64) for x in nb]


def icosphere_level(n_vertices: int) -> int:
    """The icosphere level with 10 4^L + 2 vertices (-1 if none)."""
    for L in range(10):
        if 10 * 4 ** L + 2 == n_vertices:
            return L
    return -1
