"""Sparse surface operators of a fixed triangulation: pattern once per mesh, values per shape.

The vertices move, the faces do not, so the sparsity patterns of the P1 surface gradient
(Gx, Gy, Gz), of the cotangent Laplace-Beltrami matrix and of everything built from them
(div, grad, the adjoint tension operator T, n . Delta_s (u_n n)) never change during a run.
``surface_pattern(N, faces)`` finds them once (cached on the faces); ``gradient_and_laplacian``
then fills the values of one shape with scatter-adds into fixed CSR slots, the same sums
as ``curvature.surface_gradient_matrices`` and ``curvature.laplace_beltrami_matrix`` (equal
to round-off, tested), without building and sorting COO matrices every step.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
import scipy.sparse as sp

from .curvature import face_gradient_basis, voronoi_areas
from .mesh import per_triangulation


@dataclass(frozen=True)
class SurfacePattern:
    """CSR patterns and scatter slots of the operators of one triangulation (N vertices)."""

    N: int
    g_indptr: np.ndarray      # (N + 1,) pattern of Gx, Gy, Gz (vertex i and its 1-ring)
    g_indices: np.ndarray
    g_slot: np.ndarray        # (9 M,): CSR slot of entry (face q, receiving corner r, corner c)
    g_rows: np.ndarray        # (9 M,): receiving vertex of that entry
    c_indptr: np.ndarray      # pattern of the cotangent matrix (1-ring + diagonal)
    c_indices: np.ndarray
    c_slot: np.ndarray        # (6 M + N,): slots of the edge entries (i, j), (j, i) per corner, then the diagonal
    c_rows: np.ndarray        # (nnz_c,): row of every CSR entry
    c_edge_rows: np.ndarray   # (6 M,): row of each edge entry, in c_slot's order
    grad_gather: np.ndarray   # (3 nnz_g,): grad's data from [Gx.data, Gy.data, Gz.data]
    grad_indptr: np.ndarray
    grad_indices: np.ndarray
    t_perm: np.ndarray        # T's data = div.data[t_perm] (transpose of div)
    t_indptr: np.ndarray
    t_indices: np.ndarray
    t_rows: np.ndarray        # vertex j of T's row 3 j + d, per entry


def _csr_pattern(rows: np.ndarray, cols: np.ndarray, n_rows: int, n_cols: int):
    """(indptr, indices, slot) of the CSR matrix with entries at (rows, cols), duplicates merged."""
    key = rows.astype(np.int64) * n_cols + cols
    uniq, slot = np.unique(key, return_inverse=True)
    indptr = np.concatenate([[0], np.cumsum(np.bincount(uniq // n_cols, minlength=n_rows))]).astype(np.int64)
    return indptr, (uniq % n_cols).astype(np.int64), slot.astype(np.int64)


_PATTERNS: dict[tuple, SurfacePattern] = {}


def surface_pattern(N: int, faces: np.ndarray) -> SurfacePattern:
    """The operator patterns of ``faces`` (cached on the face array's contents)."""
    return per_triangulation(_PATTERNS, N, faces, lambda f: _build_pattern(N, f))


def _build_pattern(N: int, f: np.ndarray) -> SurfacePattern:
    g_rows = np.repeat(f, 3, axis=1).reshape(-1)        # vertex receiving the average
    g_cols = np.tile(f, (1, 3)).reshape(-1)             # vertex whose value is differentiated
    g_indptr, g_indices, g_slot = _csr_pattern(g_rows, g_cols, N, N)
    # cotangent matrix: corner k weights the edge (f[k+1], f[k+2]) both ways, then the diagonal
    ei = np.concatenate([np.concatenate([f[:, (k + 1) % 3], f[:, (k + 2) % 3]]) for k in range(3)])
    ej = np.concatenate([np.concatenate([f[:, (k + 2) % 3], f[:, (k + 1) % 3]]) for k in range(3)])
    diag = np.arange(N)
    c_indptr, c_indices, c_slot = _csr_pattern(np.concatenate([ei, diag]), np.concatenate([ej, diag]), N, N)
    c_rows = np.repeat(np.arange(N), np.diff(c_indptr))
    # grad (3N, N): row 3 i + d is row i of G_d
    nnz = len(g_indices)
    lens = np.diff(g_indptr)
    grad_indptr = np.concatenate([[0], np.cumsum(np.repeat(lens, 3))]).astype(np.int64)
    grad_gather = np.concatenate([d * nnz + np.arange(g_indptr[i], g_indptr[i + 1])
                                  for i in range(N) for d in range(3)]).astype(np.int64)
    # T = W^-1 div^T W: the transpose of div's pattern, found once with the entry numbers as data
    div_num = sp.csr_matrix((np.arange(3 * nnz, dtype=float), (3 * g_indices[:, None] + np.arange(3)).reshape(-1),
                             3 * g_indptr), shape=(N, 3 * N))
    tr = div_num.T.tocsr()
    tr.sort_indices()
    t_indptr = tr.indptr.astype(np.int64)
    return SurfacePattern(N, g_indptr, g_indices, g_slot, g_rows, c_indptr, c_indices, c_slot, c_rows, ei, grad_gather,
                          grad_indptr, g_indices[grad_gather % nnz], tr.data.astype(np.int64), t_indptr,
                          tr.indices.astype(np.int64), np.repeat(np.arange(3 * N) // 3, np.diff(t_indptr)))


@nb.njit(cache=True)
def _face_terms(v: np.ndarray, f: np.ndarray):
    """Per face: twice-area normal c = (x1 - x0) x (x2 - x0) (M, 3) and the corner cotangents (M, 3)."""
    M = f.shape[0]
    c = np.empty((M, 3))
    cot = np.empty((M, 3))
    for q in range(M):
        for k in range(3):
            o, i, j = f[q, k], f[q, (k + 1) % 3], f[q, (k + 2) % 3]
            ax, ay, az = v[i, 0] - v[o, 0], v[i, 1] - v[o, 1], v[i, 2] - v[o, 2]
            bx, by, bz = v[j, 0] - v[o, 0], v[j, 1] - v[o, 1], v[j, 2] - v[o, 2]
            cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
            cot[q, k] = (ax * bx + ay * by + az * bz) / np.sqrt(cx * cx + cy * cy + cz * cz)
            if k == 0:
                c[q, 0], c[q, 1], c[q, 2] = cx, cy, cz
    return c, cot


def gradient_and_laplacian(v: np.ndarray, f: np.ndarray, pat: SurfacePattern):
    """(Gx, Gy, Gz, Lap, vertex areas) at the shape v: the P1 surface gradient (area-weighted
    average of the face gradients, 1/length), the cotangent Laplace-Beltrami operator per
    mixed Voronoi area (1/length^2) and the barycentric vertex areas (length^2)."""
    N = pat.N
    c, cot = _face_terms(np.ascontiguousarray(v, dtype=np.float64), f)
    dbl = np.sqrt(np.einsum("ij,ij->i", c, c))           # twice the face areas
    af = 0.5 * dbl
    wsum = np.bincount(f.reshape(-1), np.repeat(af, 3), N)
    inv_w = 1.0 / wsum[pat.g_rows]
    nnz = len(pat.g_indices)
    # entry (q, r, k) of G_d is A_f (grad phi_k)_d / sum of A_f at the receiving vertex r
    g = face_gradient_basis(v, f, c)
    G = []
    for d in range(3):
        vals = (af[:, None, None] * np.broadcast_to(g[:, None, :, d], (len(f), 3, 3))).reshape(-1) * inv_w
        G.append(sp.csr_matrix((np.bincount(pat.g_slot, vals, nnz), pat.g_indices, pat.g_indptr), shape=(N, N)))
    # cotangent weights: corner k's cot / 2 on the edge opposite it, rows summing to zero
    half = 0.5 * np.concatenate([np.concatenate([cot[:, k], cot[:, k]]) for k in range(3)])
    vals = np.concatenate([half, -np.bincount(pat.c_edge_rows, half, N)])
    cdata = np.bincount(pat.c_slot, vals, len(pat.c_indices))
    vor = voronoi_areas(v, f, cot, af)
    Lap = sp.csr_matrix((cdata / vor[pat.c_rows], pat.c_indices, pat.c_indptr), shape=(N, N))
    return G[0], G[1], G[2], Lap, wsum / 3.0


def div_grad_adjoint(G: tuple, w: np.ndarray, pat: SurfacePattern):
    """(div (N, 3N), grad (3N, N), T = W^-1 div^T W (3N, N)) from the gradient matrices."""
    N = pat.N
    stacked = np.stack([g.data for g in G], axis=1)                         # (nnz, 3)
    div = sp.csr_matrix((stacked.reshape(-1), (3 * pat.g_indices[:, None] + np.arange(3)).reshape(-1),
                         3 * pat.g_indptr), shape=(N, 3 * N))
    grad = sp.csr_matrix((np.concatenate([g.data for g in G])[pat.grad_gather], pat.grad_indices, pat.grad_indptr),
                         shape=(3 * N, N))
    T = sp.csr_matrix((div.data[pat.t_perm] * w[pat.t_indices] / w[pat.t_rows], pat.t_indices, pat.t_indptr),
                      shape=(3 * N, N))
    return div, grad, T
