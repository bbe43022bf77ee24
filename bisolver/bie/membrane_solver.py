"""The membrane solve at one shape: velocity and tension of an inextensible vesicle (lam = 1).

The boundary-integral equation of the paper with the surface-incompressibility constraint,

    L u + S [[f]] = u_inf,      L = (1+lam)/2 I - (1-lam) K,      div_s u = 0,

is solved for the vertex velocities u and the tension field sigma (one value per vertex),
[[f]] = f_b + T sigma (``membrane_operators``). Semi-implicit bending (Veerapaneni et al.
2009/2011): the stiff part of f_b is linearised about the current shape, f_b(X + dt u) ~
f_b(X) + dt B u with the leading-order operator B u = n Delta_s(n . Delta_s (u_n n)),
u_n = u . n (from f_b ~ -2 Delta_s H n and H = -n . Delta_s X / 2; only the normal motion
changes the shape), so the system becomes  L u + S T sigma + dt S B u = u_inf - S f_b(X).

P, the same system with L replaced by mu I (mu = (1+lam)/2), is solved directly: with
w = V u = Delta_s(n . Delta_s u) the unknowns reduce to (w, sigma), a dense 2N x 2N system
(N x N Schur complement Div S T sigma = ... for the explicit scheme, dt = 0), LU-factorised
(or preconditioned by an earlier LU: ``factorization``). For lam = 1, P is the whole system
(``MembraneSolver``); for lam != 1 it preconditions GMRES (``viscosity_contrast``).
The solve is bordered with a uniform normal velocity c n (one extra unknown c and the extra
equation q . u = 0, q the discrete volume flux) so that the discrete volume rate vanishes
exactly (S n = 0 holds only to discretisation error): for lam = 1 the border is part of the
one reduced solve (block elimination with the LU: one extra triangular solve).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..blas_threads import blas_threads, factorisation_threads
from . import krylov
from .dense import dense_matvec, dense_matvec_rmatvec, dense_times_sparse, sparse_times_dense
from .factorization import LAGGED_MAXITER, LAGGED_RTOL, Factorization
from .membrane_operators import MembraneOperators


def _border_gradient(row: tuple, dt: float) -> np.ndarray:
    """The volume row g of the bordered system for implicit step dt from (g_w per unit dt, g_sigma)."""
    g_w, g_s = row
    return np.concatenate([dt * g_w, g_s]) if dt > 0 else g_s



@dataclass
class MembraneSolution:
    """Velocity (N, 3), tension (N,), traction jump [[f]] (N, 3) and GMRES iterations."""

    u: np.ndarray
    sigma: np.ndarray
    traction: np.ndarray
    iterations: int


class MembraneSolver:
    """Solve  L u + S T sigma + dt S B u = u_inf - S f_b,  div_s u = g  at one shape, lam = 1
    (L = I; for lam != 1 see ``viscosity_contrast.ContrastMembraneSolver``; ``membrane_solver``
    picks the one for lam).

    S (3N, 3N) single layer, ``dt_implicit`` the step of the semi-implicit bending (0:
    explicit); ``lagged``: a ``Factorization`` of an earlier shape to precondition GMRES with
    instead of factorising (used when compatible). Factorisations are reused by ``solve``.
    """

    def __init__(self, S: np.ndarray, K: np.ndarray | None, lam: float, ops: MembraneOperators,
                 v: np.ndarray, dt_implicit: float = 0.0, deflate: bool = True, gmres_rtol: float = 1e-9,
                 gmres_maxiter: int = 100, volume_border: bool = True, lagged: "Factorization | None" = None) -> None:
        if not np.isfinite(lam) or lam < 0:
            raise ValueError(f"lam must be a finite number >= 0, got {lam}")
        if lam != 1.0 and type(self) is MembraneSolver:
            raise ValueError(f"MembraneSolver solves lam = 1; lam = {lam} needs membrane_solver(...) "
                             "(ContrastMembraneSolver, with the double layer K)")
        if not np.isfinite(dt_implicit) or dt_implicit < 0:
            raise ValueError(f"dt_implicit must be >= 0, got {dt_implicit}")
        self.S, self.K, self.lam, self.ops = S, K, float(lam), ops
        self.mu = 0.5 * (1.0 + self.lam)
        self.dt = float(dt_implicit)
        self.deflate = deflate
        self.gmres_rtol, self.gmres_maxiter = gmres_rtol, gmres_maxiter
        self.volume_border = volume_border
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
        """(u1, sigma1): the unbordered solve for the right-hand side mu n (no traction), the
        flux mode the volume border adds (the lam = 1 solve eliminates it inside the LU)."""
        u1, s1, _ = self._solve_P(self.mu * self.ops.normals.reshape(-1), np.zeros(self.N))
        return u1, s1

    def _velocity_and_tension(self, u_inf: np.ndarray, fb: np.ndarray, r2: np.ndarray):
        """(u (3N,), sigma (N,), GMRES iterations) for the far field and the bending traction."""
        if self.volume_border:
            u_inf = np.asarray(u_inf, dtype=float).reshape(-1)
            if self.lagged:
                u, sigma = self._solve_bordered_lagged(u_inf - dense_matvec(self.S, fb), r2)
            else:
                S_fb, Sq = dense_matvec_rmatvec(self.S, fb, self.ops.flux)   # one pass over S for both
                u, sigma = self._solve_bordered(u_inf - S_fb, r2, Sq)
            return u, sigma, 0
        r1 = np.asarray(u_inf, dtype=float).reshape(-1) - dense_matvec(self.S, fb)
        u, sigma, _ = self._solve_P(r1, r2)
        return u, sigma, 0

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
        u, sigma, its = self._velocity_and_tension(u_inf, fb, r2)
        traction = np.asarray(f_b, dtype=float).reshape(-1) + self.ops.T @ sigma
        if self.dt > 0:
            traction = traction + self.dt * (self.ops.Nm @ (self.ops.V @ u))
        return MembraneSolution(u.reshape(-1, 3), sigma, traction.reshape(-1, 3), its)


def membrane_solver(S: np.ndarray, K: np.ndarray | None, lam: float, ops: MembraneOperators, v: np.ndarray,
                    dt_implicit: float = 0.0, deflate: bool = True, gmres_rtol: float = 1e-9,
                    gmres_maxiter: int = 100, volume_border: bool = True,
                    lagged: Factorization | None = None) -> MembraneSolver:
    """The membrane solver for lam: ``MembraneSolver`` (lam = 1) or ``ContrastMembraneSolver``
    (lam != 1, GMRES on the deflated second-kind equation); ``lagged``: an earlier shape's LU to
    precondition with, where compatible."""
    if lam == 1.0:
        return MembraneSolver(S, K, lam, ops, v, dt_implicit, deflate, gmres_rtol, gmres_maxiter, volume_border, lagged)
    from .viscosity_contrast import ContrastMembraneSolver
    return ContrastMembraneSolver(S, K, lam, ops, v, dt_implicit, deflate, gmres_rtol, gmres_maxiter, volume_border,
                                  lagged)
