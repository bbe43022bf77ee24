"""Dense products on numba's threads: S x, (S x, S^T q), sparse x dense and dense x sparse.

The time step spends most of its time streaming the dense single layer S (3N x 3N); these
kernels run on numba's threads with sums that vectorise (measured per kernel in their
docstrings and in docs/solver.md).
"""
from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp


@nb.njit(cache=True, parallel=True)
def _dense_times_csc(A, indptr, indices, data, ncols):
    """A (n, m) dense times C (m, ncols) in CSC form: out[r, j] = sum_p A[r, row_p] c_p.
    Rows in blocks of four, so that each (row_p, c_p) loaded serves four rows; the same sums
    in the same order per entry."""
    n = A.shape[0]
    out = np.empty((n, ncols))
    for blk in nb.prange((n + 3) // 4):
        r0 = 4 * blk
        if r0 + 4 <= n:
            a0, a1, a2, a3 = A[r0], A[r0 + 1], A[r0 + 2], A[r0 + 3]
            for j in range(ncols):
                s0 = 0.0
                s1 = 0.0
                s2 = 0.0
                s3 = 0.0
                for p in range(indptr[j], indptr[j + 1]):
                    k = indices[p]
                    c = data[p]
                    s0 += a0[k] * c
                    s1 += a1[k] * c
                    s2 += a2[k] * c
                    s3 += a3[k] * c
                out[r0, j] = s0
                out[r0 + 1, j] = s1
                out[r0 + 2, j] = s2
                out[r0 + 3, j] = s3
        else:
            for r in range(r0, n):
                for j in range(ncols):
                    acc = 0.0
                    for p in range(indptr[j], indptr[j + 1]):
                        acc += A[r, indices[p]] * data[p]
                    out[r, j] = acc
    return out


@nb.njit(cache=True, parallel=True)
def _csr_times_dense(indptr, indices, data, B):
    """C (n, m) in CSR form times dense B (m, k): out[i] = sum_p c_p B[col_p] (row AXPYs)."""
    n = indptr.shape[0] - 1
    out = np.zeros((n, B.shape[1]))
    for i in nb.prange(n):
        for p in range(indptr[i], indptr[i + 1]):
            c = data[p]
            b = B[indices[p]]
            for j in range(B.shape[1]):
                out[i, j] += c * b[j]
    return out


# reassociation lets LLVM vectorise the sums (they run scalar without it); no nnan/ninf, so
# non-finite values still propagate
_SUM_FLAGS = {"reassoc", "contract", "nsz"}


@nb.njit(cache=True, parallel=True, fastmath=_SUM_FLAGS)
def _dense_matvec(A, x):
    """A (n, m) times x (m,): rows in blocks of four over the threads (each x_j loaded
    serves four rows); float64 sums (vectorised, so not in column order)."""
    n, m = A.shape
    out = np.empty(n)
    for blk in nb.prange((n + 3) // 4):
        r0 = 4 * blk
        if r0 + 4 <= n:
            s0 = 0.0
            s1 = 0.0
            s2 = 0.0
            s3 = 0.0
            for j in range(m):
                xj = x[j]
                s0 += A[r0, j] * xj
                s1 += A[r0 + 1, j] * xj
                s2 += A[r0 + 2, j] * xj
                s3 += A[r0 + 3, j] * xj
            out[r0] = s0
            out[r0 + 1] = s1
            out[r0 + 2] = s2
            out[r0 + 3] = s3
        else:
            for r in range(r0, n):
                acc = 0.0
                for j in range(m):
                    acc += A[r, j] * x[j]
                out[r] = acc
    return out


@nb.njit(cache=True, parallel=True, fastmath=_SUM_FLAGS)
def _dense_matvec_rmatvec(A, x, q, n_chunks):
    """(A @ x, A.T @ q) in one pass over A (each row serves its dot product with x and
    its AXPY q_i A[i]); each of n_chunks row ranges sums its A.T part into its own (m,)
    vector, and the parts are added in chunk order."""
    n, m = A.shape
    out = np.empty(n)
    part = np.zeros((n_chunks, m))
    for c in nb.prange(n_chunks):
        acc = part[c]
        for i in range(c * n // n_chunks, (c + 1) * n // n_chunks):
            qi = q[i]
            s = 0.0
            for j in range(m):
                a = A[i, j]
                s += a * x[j]
                acc[j] += a * qi
            out[i] = s
    out_t = np.zeros(m)
    for c in range(n_chunks):
        for j in range(m):
            out_t[j] += part[c, j]
    return out, out_t


def dense_matvec(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A @ x for a dense C-ordered A on numba's threads, faster than the single-threaded
    OpenBLAS the steps run with, and without OpenBLAS's copy of a float32 S to double
    (timings in docs/history.md)."""
    return _dense_matvec(A, np.ascontiguousarray(x, dtype=np.float64))


def dense_matvec_rmatvec(A: np.ndarray, x: np.ndarray, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A @ x, A.T @ q) for a dense C-ordered A, streaming A once."""
    return _dense_matvec_rmatvec(A, np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(q, dtype=np.float64),
                                 2 * nb.get_num_threads())


def sparse_times_dense(C: sp.spmatrix, B: np.ndarray) -> np.ndarray:
    """C @ B for sparse C and dense B, numba-parallel over the rows of C."""
    C = sp.csr_matrix(C)
    return _csr_times_dense(C.indptr.astype(np.int64), C.indices.astype(np.int64), C.data.astype(np.float64),
                            np.ascontiguousarray(B, dtype=np.float64))


def dense_times_sparse(A: np.ndarray, C: sp.spmatrix) -> np.ndarray:
    """A @ C for dense A and sparse C, numba-parallel over the rows of A."""
    C = sp.csc_matrix(C)
    return _dense_times_csc(np.ascontiguousarray(A), C.indptr.astype(np.int64), C.indices.astype(np.int64),
                            C.data.astype(np.float64), C.shape[1])
