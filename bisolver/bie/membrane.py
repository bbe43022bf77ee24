"""Inextensible membrane: tension from the surface-incompressibility constraint, traction jump.

Traction jump (PHYSICS.md):  [[f]] = f_b + f_t,  f_t = T sigma = 2 H sigma n - grad_s sigma,
units kappa/a^3 (sigma in kappa/a^2). Discretely T = W^-1 div^T W (W: vertex areas), the exact
adjoint of the divergence, which approximates 2 H sigma n - grad_s sigma to O(h) and makes the
tension do no work on admissible velocities. The boundary-integral equation of the paper,

    L u + S [[f]] = u_inf,      L = (1+lam)/2 I - (1-lam) K,      div_s u = 0,

is solved for the vertex velocities u and the tension field sigma (one value per vertex).
Semi-implicit bending (Veerapaneni et al. 2009/2011): the stiff part of f_b is linearised
about the current shape, f_b(X + dt u) ~ f_b(X) + dt B u with the leading-order operator
B u = n Delta_s(n . Delta_s (u_n n)), u_n = u . n (from f_b ~ -2 Delta_s H n and
H = -n . Delta_s X / 2; only the normal motion changes the shape), so
the system becomes  L u + S T sigma + dt S B u = u_inf - S f_b(X).

Solution: P, the same system with L replaced by mu I (mu = (1+lam)/2), is solved directly:
with w = V u = Delta_s(n . Delta_s u) the unknowns reduce to (w, sigma), a dense 2N x 2N
system (N x N Schur complement Div S T sigma = ... for the explicit scheme, dt = 0) that is
LU-factorised once per step. For lam = 1, P is the whole system. Otherwise GMRES on the
right-preconditioned system A P^-1 with the Wielandt-deflated double layer (``operators``)
converges in a number of iterations that does not grow with lam (measured in the tests).
The solve is bordered with a uniform normal velocity c n (one extra unknown c and the extra
equation q . u = 0, q the discrete volume flux) so that the discrete volume rate vanishes
exactly (S n = 0 holds only to discretisation error). For lam = 1 the border is part of the
one reduced solve (block elimination with the LU: one extra triangular solve); for lam != 1
the response to c = 1 is a second GMRES solve.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from . import krylov
from ..blas_threads import blas_threads, factorisation_threads
from ..surface.geometry import area_volume_and_gradients
from ..surface.mesh_quality import guarded_curvature
from ..surface.differential_operators import div_grad_adjoint, gradient_and_laplacian, surface_pattern
from .layer_potentials import rigid_modes


@dataclass
class MembraneOperators:
    """Sparse surface operators at one shape (N vertices; vectors flattened as 3 i + d)."""

    normals: np.ndarray      # (N, 3) outward unit normals
    H: np.ndarray            # (N,) mean curvature, +1 on the unit sphere
    weights: np.ndarray      # (N,) vertex areas (quadrature weights)
    div: sp.csr_matrix       # (N, 3N): div_s u
    T: sp.csr_matrix         # (3N, N): sigma -> 2 H sigma n - grad_s sigma
    Nm: sp.csr_matrix        # (3N, N): w -> w n
    V: sp.csr_matrix         # (N, 3N): u -> Delta_s(n . Delta_s ((u . n) n))
    grad: sp.csr_matrix      # (3N, N): sigma -> grad_s sigma
    flux: np.ndarray         # (3N,): q with q . u = dV/dt for the normal motion (u . n) n
    fit: object              # curvature.FittedCurvature of this shape (H, K, n, Delta_s H)
    lap: sp.csr_matrix       # (N, N): Delta_s
    n_lap: sp.csr_matrix     # (N, 3N): u -> n . Delta_s ((u . n) n)   (V = lap @ n_lap)


def membrane_operators(v: np.ndarray, f: np.ndarray, tension_operator: str = "adjoint",
                       fit_ridge: float = 0.0) -> MembraneOperators:
    """Build the tension/bending operators at the shape (v, f).

    tension_operator: "adjoint" (default, T = W^-1 div^T W, energy-consistent) or "pointwise"
    (T sigma = 2 H sigma n - grad_s sigma with fitted H and n). fit_ridge: stabilisation of
    the curvature fits (``curvature.fitted_curvature``; 0 = plain fits).
    """
    if tension_operator not in ("adjoint", "pointwise"):
        raise ValueError(f"tension_operator must be 'adjoint' or 'pointwise', got {tension_operator!r}")
    N = len(v)
    f = np.ascontiguousarray(f, dtype=np.int64)
    fit, _ = guarded_curvature(v, f, ridge=fit_ridge)   # 1-ring fallback where the 2-ring fit folds over
    n, H = fit.normals, fit.H
    pat = surface_pattern(N, f)   # the sparsity patterns of this triangulation, found once per mesh
    Gx, Gy, Gz, Lap, w = gradient_and_laplacian(v, f, pat)
    # w: barycentric vertex areas, so that sum_i w_i (div u)_i is exactly the area rate
    # div (N, 3N): column 3 j + d from G_d; grad (3N, N): row 3 i + d from G_d;
    # T = W^-1 div^T W, the exact discrete adjoint of div, so the tension does no work on
    # any velocity that satisfies the constraint (<T sigma, u>_W = <sigma, div u>_W)
    div, grad, T = div_grad_adjoint((Gx, Gy, Gz), w, pat)
    Nm = sp.csr_matrix((n.reshape(-1), np.repeat(np.arange(N), 3), np.arange(3 * N + 1)), shape=(3 * N, N))
    if tension_operator == "pointwise":
        T = (Nm @ sp.diags(2.0 * H) - grad).tocsr()
    # only the normal part of u moves the shape, so B acts on (u . n) n:
    # (n . Delta_s((u . n) n))_i = sum_j Lap_ij (n_i . n_j) (u_j . n_j), n_lap[i, 3 j + d] = Lap_ij (n_i . n_j) n_j[d]
    cols = Lap.indices
    nn = np.einsum("kd,kd->k", n[pat.c_rows], n[cols])
    n_lap = sp.csr_matrix((((Lap.data * nn)[:, None] * n[cols]).reshape(-1), (3 * cols[:, None] + np.arange(3)).reshape(-1),
                           3 * Lap.indptr), shape=(N, 3 * N))
    V = (Lap @ n_lap).tocsr()
    _, _, _, gV = area_volume_and_gradients(v, f)
    flux = (np.einsum("ij,ij->i", gV, n)[:, None] * n).reshape(-1)
    return MembraneOperators(n, H, w, div, T, Nm, V, grad, flux, fit, Lap, n_lap)


def volume_gradient(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Exact nodal gradient dV/dx_i (N, 3) of the enclosed volume V = (1/6) sum x0.(x1 x x2)."""
    g = np.zeros_like(v)
    for k in range(3):
        c = np.cross(v[f[:, (k + 1) % 3]], v[f[:, (k + 2) % 3]]) / 6.0
        for d in range(3):
            g[:, d] += np.bincount(f[:, k], c[:, d], len(v))
    return g


def tension_traction(ops: MembraneOperators, sigma: np.ndarray) -> np.ndarray:
    """f_t = 2 H sigma n - grad_s sigma, (N, 3)."""
    return (ops.T @ np.asarray(sigma, dtype=float)).reshape(-1, 3)


@nb.njit(cache=True, parallel=True)
def _dense_times_csc(A, indptr, indices, data, ncols):
    """A (n, m) dense times C (m, ncols) in CSC form: out[r, j] = sum_p A[r, row_p] c_p.
    Rows in blocks of four, so that each (row_p, c_p) loaded serves four rows (measured:
    2.5x faster than row by row at level 3); the same sums in the same order per entry."""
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


# reassociation lets LLVM vectorise the sums (without it they run scalar: measured at level 3,
# 1.3 ms per S product, compute-bound); no nnan/ninf, so non-finite values still propagate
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
    """A @ x for a dense C-ordered A on numba's threads (measured at level 3, S 1926 x 1926:
    1.33 ms in float64 and 0.81 ms in float32, against 1.59 ms for single-threaded OpenBLAS,
    which the steps run with)."""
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


LAGGED_MAXITER = 20
LAGGED_RTOL = 1e-6    # true relative residual of the lagged-LU preconditioned GMRES (``krylov``; measured, strong LAOE
                      # cycle: D within 4e-8 and N1 within 5e-7 of rtol 1e-8, 1.5 fewer iterations)
LAGGED_DT_RATIO = 2.5  # a factorisation preconditions solves whose implicit dt is within this factor
                       # (measured, strong LAOE cycle: 1.5 -> 2.5 refactorises 29 -> 20 times in 138
                       # solves for 7.8 -> 8.5 GMRES iterations)


def _border_gradient(row: tuple, dt: float) -> np.ndarray:
    """The volume row g of the bordered system for implicit step dt from (g_w per unit dt, g_sigma)."""
    g_w, g_s = row
    return np.concatenate([dt * g_w, g_s]) if dt > 0 else g_s


@dataclass
class Factorization:
    """LU factors of the reduced system at one shape, reusable as a preconditioner at nearby
    shapes with the same N, mu and (within a factor LAGGED_DT_RATIO) the same implicit step.

    ``lu`` (LAPACK's packed factors and pivots, double) solves directly; ``lu_single``, the
    same factors rounded to float32, preconditions: a lagged LU is an approximation of the
    current matrix anyway, and the single-precision triangular solves stream half the
    memory (measured on the strong LAOE cycle at level 3: 80.5 -> 75.8 ms per step, the
    same steps, D within 7e-8)."""

    lu: tuple
    dt: float
    mu: float
    N: int
    history: list = field(default_factory=list)   # [(t, z)]: the latest reduced solutions, oldest first
    lu_single: tuple | None = None
    border_row: tuple | None = None   # (Nm^T S^T q, T^T S^T q) at the LU's shape: the volume row's
                                      # d(q . S y)/dw (per unit dt) and d/dsigma, for the preconditioner

    def precondition(self, x: np.ndarray) -> np.ndarray:
        """Approximate Q^-1 x by the single-precision factors (the double ones if absent)."""
        if self.lu_single is None:
            return sla.lu_solve(self.lu, x, check_finite=False)
        y = sla.lu_solve(self.lu_single, x.astype(np.float32), check_finite=False)
        return y.astype(np.float64)

    def compatible(self, N: int, mu: float, dt: float) -> bool:
        if N != self.N or mu != self.mu or (dt > 0) != (self.dt > 0):
            return False
        return dt == 0 or 1 / LAGGED_DT_RATIO <= dt / self.dt <= LAGGED_DT_RATIO

    def remember(self, z: np.ndarray, t: float | None) -> None:
        """Keep z, solved for time t, as a first guess; a retried (shorter) step replaces
        the solutions of the attempts it supersedes (those at t or later)."""
        if t is None:
            self.history = [(None, z)]
            return
        self.history = [(s, y) for s, y in self.history if s is not None and s < t][-2:] + [(t, z)]

    def first_guess(self, t: float | None, size: int) -> np.ndarray | None:
        """Extrapolation in time of the last solutions to t: quadratic through the last three
        (the reduced unknowns are smooth in time: O(dt^3) off; measured on the strong LAOE
        cycle, 6.65 -> 6.32 GMRES iterations per step against linear), linear through two,
        else the last one."""
        h = [(s, y) for s, y in self.history if y.shape == (size,)]
        if not h:
            return None
        s2, z2 = h[-1]
        if t is None or len(h) < 2 or s2 is None or h[-2][0] is None or not h[-2][0] < s2 < t:
            return z2
        s1, z1 = h[-2]
        if len(h) >= 3 and h[-3][0] is not None and h[-3][0] < s1:
            s0, z0 = h[-3]   # Lagrange weights of the quadratic through (s0, s1, s2) at t
            l0 = (t - s1) * (t - s2) / ((s0 - s1) * (s0 - s2))
            l1 = (t - s0) * (t - s2) / ((s1 - s0) * (s1 - s2))
            l2 = (t - s0) * (t - s1) / ((s2 - s0) * (s2 - s1))
            return l0 * z0 + l1 * z1 + l2 * z2
        return z2 + (t - s2) / (s2 - s1) * (z2 - z1)


@dataclass
class MembraneSolution:
    """Velocity (N, 3), tension (N,), traction jump [[f]] (N, 3) and GMRES iterations."""

    u: np.ndarray
    sigma: np.ndarray
    traction: np.ndarray
    iterations: int


class MembraneSolver:
    """Solve  L u + S T sigma + dt S B u = u_inf - S f_b,  div_s u = g  at one shape.

    S (3N, 3N) single layer, K (3N, 3N) double layer (None for lam = 1), ``dt_implicit`` the
    step of the semi-implicit bending (0: explicit). Factorisations are reused by ``solve``.
    """

    def __init__(self, S: np.ndarray, K: np.ndarray | None, lam: float, ops: MembraneOperators,
                 v: np.ndarray, dt_implicit: float = 0.0, deflate: bool = True, gmres_rtol: float = 1e-9,
                 gmres_maxiter: int = 100, volume_border: bool = True, lagged: "Factorization | None" = None) -> None:
        if not np.isfinite(lam) or lam < 0:
            raise ValueError(f"lam must be a finite number >= 0, got {lam}")
        if lam != 1.0 and K is None:
            raise ValueError("the double layer K is needed for lam != 1")
        if not np.isfinite(dt_implicit) or dt_implicit < 0:
            raise ValueError(f"dt_implicit must be >= 0, got {dt_implicit}")
        self.S, self.K, self.lam, self.ops = S, K, float(lam), ops
        self.mu = 0.5 * (1.0 + self.lam)
        self.dt = float(dt_implicit)
        self.deflate = deflate
        self.gmres_rtol, self.gmres_maxiter = gmres_rtol, gmres_maxiter
        self.volume_border = volume_border
        self._flux_cache = None
        if self.lam != 1.0:
            w3 = np.repeat(ops.weights, 3)
            self.w3 = w3
            self.Psi = rigid_modes(v, ops.weights)
            nu = ops.normals.reshape(-1)
            self.nu = nu / np.sqrt(np.sum(w3 * nu * nu))
        N = ops.H.shape[0]
        self.N = N
        self.lagged_iterations = 0
        self.t_eval: float | None = None
        if lagged is not None and lagged.compatible(N, self.mu, self.dt):
            # reuse an earlier shape's factorisation as the preconditioner of GMRES on the
            # current (matrix-free) reduced system; see _solve_reduced
            self.factorization = lagged
            self.lagged = True
        else:
            self.lagged = False
            self.factorization = self._factorise()

    def _factorise(self) -> "Factorization":
        Q = self._reduced_matrix()
        with blas_threads(factorisation_threads()):
            lu = sla.lu_factor(Q, check_finite=False, overwrite_a=True)
        lu_single = (lu[0].astype(np.float32), lu[1])   # (astype keeps LAPACK's column order)
        return Factorization(lu, self.dt, self.mu, self.N, lu_single=lu_single)

    def _reduced_matrix(self) -> np.ndarray:
        """The dense reduced matrix Q: [[mu I + dt V S Nm, V S T], [dt div S Nm, div S T]]
        (semi-implicit, 2N x 2N) or div S T (explicit, N x N)."""
        ops, S, N = self.ops, self.S, self.N
        if self.dt > 0:
            # S R with R = [dt Nm, T] in one pass over S, then [n_lap; div] and lap from the left
            SR = dense_times_sparse(S, sp.hstack([self.dt * ops.Nm, ops.T]))            # (3N, 2N)
            Q = sparse_times_dense(sp.vstack([ops.n_lap, ops.div]), SR)                # (2N, 2N)
            Q[:N] = sparse_times_dense(ops.lap, Q[:N])
            Q[np.arange(N), np.arange(N)] += self.mu
            return Q
        return sparse_times_dense(ops.div, dense_times_sparse(S, ops.T))

    def _S_times_R(self, z: np.ndarray) -> np.ndarray:
        """S y with y = dt Nm w + T sigma (z = (w, sigma); y = T sigma explicitly)."""
        ops, N = self.ops, self.N
        if self.dt > 0:
            return dense_matvec(self.S, self.dt * (ops.Nm @ z[:N]) + ops.T @ z[N:])
        return dense_matvec(self.S, ops.T @ z)

    def _reduced_from(self, z: np.ndarray, Sy: np.ndarray) -> np.ndarray:
        """Q z given Sy = S R z: (mu w + V Sy, div Sy) (semi-implicit) or div Sy (explicit)."""
        ops, N = self.ops, self.N
        if self.dt > 0:
            return np.concatenate([self.mu * z[:N] + ops.V @ Sy, ops.div @ Sy])
        return ops.div @ Sy

    def _reduced_matvec(self, z: np.ndarray) -> np.ndarray:
        """The reduced operator applied matrix-free: (w, sigma) -> (mu w + V y, div y) with
        y = S (dt w n + T sigma) (semi-implicit), or sigma -> div S T sigma (explicit)."""
        return self._reduced_from(z, self._S_times_R(z))

    def _lu(self, x: np.ndarray) -> np.ndarray:
        """Q^-1 x with the factorisation in use: exact (a fresh LU) or the lagged preconditioner."""
        if self.lagged:
            return self.factorization.precondition(x)
        return sla.lu_solve(self.factorization.lu, x, check_finite=False)

    def _solve_reduced(self, rhs: np.ndarray, border: "tuple | None" = None):
        """Solve the reduced (w, sigma) system Q z = rhs: LU, or GMRES preconditioned by a
        lagged LU. With ``border = (b, g, d, rhs_c)`` (fresh LU only; the lagged bordered
        solve is ``_solve_bordered_lagged``) solve instead the bordered system

            Q z + b c = rhs,   g . z + d c = rhs_c,

        by block elimination with the LU; returns (z, c)."""
        fac = self.factorization
        if not self.lagged:
            z0 = self._lu(rhs)
            if border is None:
                fac.remember(z0, self.t_eval)
                return z0
            b, g, d, rhs_c = border
            zb = self._lu(b)
            c = (rhs_c - g @ z0) / (d - g @ zb)
            fac.remember(np.concatenate([z0 - c * zb, [c]]), self.t_eval)
            return z0 - c * zb, c
        if border is not None:
            raise ValueError("a bordered solve with a lagged LU goes through _solve_bordered_lagged")
        # the previous steps' solutions, extrapolated to this one, are a good first guess
        res = krylov.gmres(self._reduced_matvec, rhs, self._lu, x0=fac.first_guess(self.t_eval, rhs.shape[0]),
                           rtol=LAGGED_RTOL, maxiter=LAGGED_MAXITER)
        self.lagged_iterations += res.iterations
        if not res.converged:  # the old factorisation is too far from this shape: refactorise
            self.lagged = False
            self.factorization = self._factorise()
            return self._solve_reduced(rhs)
        fac.remember(res.x, self.t_eval)
        return res.x

    # -- the direct part P^-1 ------------------------------------------------------------
    def _solve_P(self, r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Solve mu u + S T sigma + dt S Nm V u = r1, div u = r2; returns (u, sigma, w)."""
        ops, mu = self.ops, self.mu
        if self.dt > 0:
            z = self._solve_reduced(np.concatenate([ops.V @ r1, ops.div @ r1 - mu * r2]))
            w, sigma = z[:self.N], z[self.N:]
        else:
            z = sigma = self._solve_reduced(ops.div @ r1 - mu * r2)
            w = np.zeros(self.N)
        return (r1 - self._S_times_R(z)) / mu, sigma, w

    def _extra(self, u: np.ndarray) -> np.ndarray:
        """(A - P) u: the double layer and the deflation terms."""
        out = -(1.0 - self.lam) * (self.K @ u)
        if self.deflate:
            out += (self.mu - 1.0) * (self.Psi @ (self.Psi.T @ (self.w3 * u)))
            out += (self.mu - self.lam) * self.nu * np.dot(self.nu, self.w3 * u)
        return out

    def _solve_raw(self, r1: np.ndarray, r2: np.ndarray, with_iterations: bool = False):
        """The saddle-point solve for right-hand sides (r1, r2), without volume bordering."""
        N = self.N
        its = 0
        if self.lam == 1.0:
            u, sigma, w = self._solve_P(r1, r2)
        else:
            n3 = 3 * N

            def matvec(y):
                u_, s_, w_ = self._solve_P(y[:n3], y[n3:])
                out = y.copy()
                out[:n3] += self._extra(u_)
                return out

            op = spla.LinearOperator((4 * N, 4 * N), matvec=matvec, dtype=float)
            counter = [0]

            def cb(_):
                counter[0] += 1

            b = np.concatenate([r1, r2])
            y, info = spla.gmres(op, b, rtol=self.gmres_rtol, atol=0.0, restart=self.gmres_maxiter,
                                 maxiter=self.gmres_maxiter, callback=cb, callback_type="pr_norm")
            if info != 0:
                raise RuntimeError(f"GMRES did not converge in {self.gmres_maxiter} iterations (lam = {self.lam})")
            its = counter[0]
            u, sigma, w = self._solve_P(y[:n3], y[n3:])
            if self.deflate:
                u = u + (self.mu - 1.0) * (self.Psi @ (self.Psi.T @ (self.w3 * u)))
        if with_iterations:
            return u, sigma, its
        return u, sigma

    def _solve_bordered(self, r1: np.ndarray, r2: np.ndarray, Sq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """lam = 1 with the volume border: mu u + S y = r1 + c mu n, div u = r2, q . u = 0,
        y = T sigma + dt n V u. With u = (r1 + c mu n - S y) / mu the reduced system gains the
        column -mu (V n, div n) for c and the row (q . S y, -mu q . n) = q . r1 (Sq = S^T q)."""
        ops, mu, N = self.ops, self.mu, self.N
        n_flat = ops.normals.reshape(-1)
        q = ops.flux
        fac = self.factorization
        fac.border_row = self._border_row(Sq)   # kept for the lagged solves this LU will precondition
        rhs, b, d = self._border_system(r1, r2)
        z, c = self._solve_reduced(rhs, (b, _border_gradient(fac.border_row, self.dt), d, np.dot(q, r1)))
        sigma = z[N:] if self.dt > 0 else z
        return (r1 + c * mu * n_flat - self._S_times_R(z)) / mu, sigma

    def _border_row(self, Sq: np.ndarray) -> tuple:
        """(d(q . S y)/dw per unit dt (None explicitly), d(q . S y)/d sigma) from Sq = S^T q."""
        gw = self.ops.Nm.T @ Sq if self.dt > 0 else None
        return gw, self.ops.T.T @ Sq

    def _S_transpose_q(self) -> np.ndarray:
        """S^T q alone (one pass over S; the solves get it with S f_b, or need it rarely)."""
        return dense_matvec_rmatvec(self.S, np.zeros(3 * self.N), self.ops.flux)[1]

    def _border_system(self, r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The reduced right-hand side, the border column b (the response to c) and corner d."""
        ops, mu = self.ops, self.mu
        n_flat = ops.normals.reshape(-1)
        if self.dt > 0:
            b = -mu * np.concatenate([ops.V @ n_flat, ops.div @ n_flat])
            rhs = np.concatenate([ops.V @ r1, ops.div @ r1 - mu * r2])
        else:
            b = -mu * (ops.div @ n_flat)
            rhs = ops.div @ r1 - mu * r2
        return rhs, b, -mu * np.dot(ops.flux, n_flat)

    def _solve_bordered_lagged(self, r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``_solve_bordered`` by GMRES with the lagged LU, without the pass over S for S^T q:
        the volume row's q . S y comes from the product S y that each application of the
        operator makes anyway, and the preconditioner eliminates the border with the row of
        the LU's shape (Factorization.border_row). S y of the solution, for u, is the same
        combination of those products as the solution is of the vectors (krylov's weights):
        two passes over S per solve fewer than ``_solve_bordered``."""
        ops, mu, N, fac = self.ops, self.mu, self.N, self.factorization
        n_flat = ops.normals.reshape(-1)
        q = ops.flux
        rhs, b, d = self._border_system(r1, r2)
        n = rhs.shape[0]
        # the LU shape's row; an LU that has not solved a bordered system yet: this shape's
        row = fac.border_row if fac.border_row is not None else self._border_row(self._S_transpose_q())
        g_lu = _border_gradient(row, self.dt)
        zb = fac.precondition(b)
        s_c = d - g_lu @ zb
        products = []   # S y of every vector the operator is applied to

        def op_mv(x):
            Sy = self._S_times_R(x[:n])
            products.append(Sy)
            out = np.empty(n + 1)
            out[:n] = self._reduced_from(x[:n], Sy) + b * x[n]
            out[n] = q @ Sy + d * x[n]
            return out

        def prec_mv(x):
            y = fac.precondition(x[:n])
            c = (x[n] - g_lu @ y) / s_c
            out = np.empty(n + 1)
            out[:n] = y - c * zb
            out[n] = c
            return out

        full_rhs = np.concatenate([rhs, [np.dot(q, r1)]])
        res = krylov.gmres(op_mv, full_rhs, prec_mv, x0=fac.first_guess(self.t_eval, n + 1), rtol=LAGGED_RTOL,
                           maxiter=LAGGED_MAXITER)
        self.lagged_iterations += res.iterations
        if not res.converged:   # the old factorisation is too far from this shape: refactorise
            self.lagged = False
            self.factorization = self._factorise()
            return self._solve_bordered(r1, r2, self._S_transpose_q())
        fac.remember(res.x, self.t_eval)
        z, c = res.x[:n], res.x[n]
        Sy = res.weights @ np.array(products)
        sigma = z[N:] if self.dt > 0 else z
        return (r1 + c * mu * n_flat - Sy) / mu, sigma

    def _flux_response(self) -> tuple[np.ndarray, np.ndarray]:
        """(u1, sigma1) solving the system with right-hand side mu n (no traction), cached."""
        if self._flux_cache is None:
            saved = self.volume_border
            self.volume_border = False
            try:
                sol = self._solve_raw(self.mu * self.ops.normals.reshape(-1), np.zeros(self.N))
            finally:
                self.volume_border = saved
            self._flux_cache = sol
        return self._flux_cache

    def solve(self, u_inf: np.ndarray, f_b: np.ndarray, div_target: np.ndarray | float = 0.0,
              t_eval: float | None = None) -> MembraneSolution:
        """Velocity, tension and traction jump for the far field u_inf (N, 3) and the
        bending traction f_b (N, 3); ``div_target`` the imposed div_s u (0: inextensible).
        t_eval: the time this solve belongs to (lets a lagged solve extrapolate its first
        guess from the earlier solutions)."""
        N = self.N
        self.t_eval = t_eval
        fb = np.asarray(f_b, dtype=float).reshape(-1)
        r2 = np.broadcast_to(np.asarray(div_target, dtype=float), (N,)).astype(float)
        if self.volume_border and self.lam == 1.0:
            u_inf = np.asarray(u_inf, dtype=float).reshape(-1)
            if self.lagged:
                u, sigma = self._solve_bordered_lagged(u_inf - dense_matvec(self.S, fb), r2)
            else:
                S_fb, Sq = dense_matvec_rmatvec(self.S, fb, self.ops.flux)   # one pass over S for both
                u, sigma = self._solve_bordered(u_inf - S_fb, r2, Sq)
            its = 0
        else:
            r1 = np.asarray(u_inf, dtype=float).reshape(-1) - dense_matvec(self.S, fb)
            u, sigma, its = self._solve_raw(r1, r2, with_iterations=True)
        if self.volume_border and self.lam != 1.0:
            # exact discrete volume constraint: add c times the response to a uniform normal
            # velocity (the flux mode that S n = 0 leaves to discretisation error)
            u1, s1 = self._flux_response()
            q = self.ops.flux
            c = -np.dot(q, u) / np.dot(q, u1)
            u, sigma = u + c * u1, sigma + c * s1
        traction = np.asarray(f_b, dtype=float).reshape(-1) + self.ops.T @ sigma
        if self.dt > 0:
            traction = traction + self.dt * (self.ops.Nm @ (self.ops.V @ u))
        return MembraneSolution(u.reshape(-1, 3), sigma, traction.reshape(-1, 3), its)
