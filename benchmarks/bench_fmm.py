"""Where a Stokes FMM (fmm3dpy, Flatiron FMM3D) beats direct summation for the single layer.

Run: pip install fmm3dpy; python benchmarks/bench_fmm.py [--levels 3,4,5,6]

The far-field part of the single layer at the vertices, u_i = (1/8 pi) sum_{j != i} G(x_i, x_j)
A_j f_j (the vertex rule of ``operators``; the near-field corrections are local and O(N)),
evaluated three ways on the unit icosphere with a random density: (1) the dense matrix
(assembly once per shape, then a 3N x 3N matvec per GMRES iteration; what bisolver does),
(2) matrix-free direct summation (numba, parallel), (3) fmm3dpy.stfmm3d at eps 1e-6 and
1e-9. Prints time per application and relative error against (2). Ratios within one run.
"""
from __future__ import annotations

import argparse
import os
import time

import numba as nb
import numpy as np

import bisolver
from bisolver.surface.geometry import vertex_areas


@nb.njit(parallel=True, cache=True)
def direct_sum(x, q):
    """u_i = sum_{j != i} (q_j / r + r (r . q_j) / r^3), r = x_i - x_j (Stokeslet, 8 pi units)."""
    n = x.shape[0]
    out = np.zeros((n, 3))
    for i in nb.prange(n):
        a0 = a1 = a2 = 0.0
        for j in range(n):
            if j == i:
                continue
            d0 = x[i, 0] - x[j, 0]; d1 = x[i, 1] - x[j, 1]; d2 = x[i, 2] - x[j, 2]
            ir = 1.0 / np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
            dq = (d0 * q[j, 0] + d1 * q[j, 1] + d2 * q[j, 2]) * ir * ir * ir
            a0 += q[j, 0] * ir + d0 * dq; a1 += q[j, 1] * ir + d1 * dq; a2 += q[j, 2] * ir + d2 * dq
        out[i, 0] = a0; out[i, 1] = a1; out[i, 2] = a2
    return out


@nb.njit(parallel=True, cache=True)
def dense_matrix(x, w):
    """The 3N x 3N matrix of the same sum with weights w_j (assembly)."""
    n = x.shape[0]
    M = np.zeros((3 * n, 3 * n))
    for i in nb.prange(n):
        for j in range(n):
            if j == i:
                continue
            d = x[i] - x[j]
            ir = 1.0 / np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            for a in range(3):
                for b in range(3):
                    M[3 * i + a, 3 * j + b] = w[j] * ((ir if a == b else 0.0) + d[a] * d[b] * ir ** 3)
    return M


def _time(fn, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", default="3,4,5,6")
    args = ap.parse_args()
    import fmm3dpy
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; fmm3dpy {getattr(fmm3dpy, '__version__', '')}")
    print(f"{'level':>5} {'N':>6} {'dense assembly s':>17} {'dense matvec ms':>16} {'direct ms':>10} "
          f"{'fmm 1e-6 ms':>12} {'err':>8} {'fmm 1e-9 ms':>12} {'err':>8}")
    rng = np.random.default_rng(0)
    direct_sum(np.random.rand(10, 3), np.random.rand(10, 3))
    dense_matrix(np.random.rand(10, 3), np.ones(10))
    for level in (int(s) for s in args.levels.split(",")):
        x, f = bisolver.icosphere(level)
        n = len(x)
        w = vertex_areas(x, f) / (8 * np.pi)
        dens = rng.normal(size=(n, 3))
        q = w[:, None] * dens
        t_dir, ref = _time(lambda: direct_sum(x, q))
        if 3 * n * 3 * n * 8 < 2e9:   # dense only while the matrix fits in 2 GB
            t_asm, M = _time(lambda: dense_matrix(x, w), repeat=1)
            t_mv, u = _time(lambda: M @ dens.reshape(-1), repeat=5)
            assert np.allclose(u.reshape(-1, 3), ref, rtol=1e-10, atol=1e-12)
            dense = f"{t_asm:>17.3f} {1e3 * t_mv:>16.2f}"
            del M
        else:
            dense = f"{'(> 2 GB)':>17} {'-':>16}"
        cols = []
        for eps in (1e-6, 1e-9):
            # FMM3D's Stokeslet is G/2 in our normalisation (sum of (I/r + r r / r^3) sigma / 2)
            t_f, out = _time(lambda: fmm3dpy.stfmm3d(eps=eps, sources=np.ascontiguousarray(x.T), stoklet=np.ascontiguousarray(q.T), ifppreg=1))
            u_f = np.asarray(out.pot).reshape(3, n).T
            scale = np.sum(u_f * ref) / np.sum(u_f * u_f)
            err = np.abs(scale * u_f - ref).max() / np.abs(ref).max()
            cols.append(f"{1e3 * t_f:>12.2f} {err:>8.1e}")
        print(f"{level:>5} {n:>6} {dense} {1e3 * t_dir:>10.2f} {cols[0]} {cols[1]}  (FMM scale factor {scale:.4f})", flush=True)


if __name__ == "__main__":
    main()
