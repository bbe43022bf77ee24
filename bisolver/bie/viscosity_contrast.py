"""The membrane solve for a viscosity contrast (lam != 1): GMRES on the deflated equation.

The second-kind equation L u + S [[f]] = u_inf, L = (1+lam)/2 I - (1-lam) K, is solved by
GMRES on the right-preconditioned system A P^-1, P the lam = 1-type direct solve with mu I in
place of L (``membrane_solver``), and the double layer Wielandt-deflated (``layer_potentials.
Deflation``: rigid modes, eigenvalue 1 -> mu, and the normal mode, lam -> mu, mu = (1+lam)/2),
so that the iterations do not grow with lam (measured in tests/test_membrane.py). The volume
border (a uniform normal velocity c n, c fixed by q . u = 0, q the discrete volume flux) is one
more unknown and one more row of the same GMRES: the preconditioner borders P^-1 with its own
response to mu n, so that the row is the identity in the preconditioned unknowns, and one solve
does what the raw solve and a second solve for the flux response did (docs/solver.md, "lam != 1").

With a lagged LU (a ``Factorization`` of an earlier shape) P^-1 is applied approximately, by
the LU without inner iterations, and the outer GMRES applies P itself (one more pass over S
per iteration): it still solves the current equation to ``gmres_rtol``, and a step pays
no O(N^3) factorisation (docs/solver.md, "lam != 1").
"""
from __future__ import annotations

import numpy as np

from . import krylov
from .dense import dense_matvec
from .factorization import Factorization
from .layer_potentials import Deflation
from .membrane_operators import MembraneOperators
from .membrane_solver import MembraneSolver

LAGGED_CONTRAST_MAXITER = 40   # outer iterations a lagged LU may take before a fresh one replaces it


class ContrastMembraneSolver(MembraneSolver):
    """``MembraneSolver`` for lam != 1: GMRES on A P^-1 with the deflated double layer K."""

    def __init__(self, S: np.ndarray, K: np.ndarray | None, lam: float, ops: MembraneOperators,
                 v: np.ndarray, dt_implicit: float = 0.0, deflate: bool = True, gmres_rtol: float = 1e-9,
                 gmres_maxiter: int = 100, volume_border: bool = True, lagged: Factorization | None = None) -> None:
        if K is None:
            raise ValueError("the double layer K is needed for lam != 1")
        super().__init__(S, K, lam, ops, v, dt_implicit, deflate, gmres_rtol, gmres_maxiter, volume_border, lagged)
        self.deflation = Deflation.at(v, ops.weights, ops.normals, self.lam)

    def _extra(self, u: np.ndarray) -> np.ndarray:
        """(A - P) u: the double layer and the deflation terms."""
        out = -(1.0 - self.lam) * dense_matvec(self.K, u)
        if self.deflate:
            self.deflation.add_to(out, u)
        return out

    def _solve_reduced(self, rhs: np.ndarray, border: "tuple | None" = None) -> np.ndarray:
        """Q^-1 rhs by the LU in use alone: exact for a fresh LU, approximate for a lagged one
        (the outer GMRES then applies P itself, ``_apply_P``)."""
        return self._lu(rhs)

    def _apply_P(self, u: np.ndarray, sigma: np.ndarray) -> np.ndarray:
        """P (u, sigma) = (mu u + S (T sigma + dt Nm V u), div u) at the current shape."""
        ops = self.ops
        z = np.concatenate([ops.V @ u, sigma]) if self.dt > 0 else sigma
        return np.concatenate([self.mu * u + self._S_times_R(z), ops.div @ u])

    def _outer_gmres(self, matvec, rhs: np.ndarray) -> "krylov.GmresResult | None":
        """GMRES on the preconditioned operator ``matvec`` (iterations counted against the LU in
        use); None when a lagged LU did not converge within LAGGED_CONTRAST_MAXITER: the shape has
        moved too far from it, so a fresh LU replaces it and the caller solves again."""
        lagged = self.lagged
        maxiter = min(self.gmres_maxiter, LAGGED_CONTRAST_MAXITER) if lagged else self.gmres_maxiter
        res = krylov.gmres(matvec, rhs, rtol=self.gmres_rtol, maxiter=maxiter)
        if lagged:
            self.lagged_iterations += res.iterations
            if not res.converged:
                self.lagged = False
                self.factorization = self._factorise()
                return None
        else:
            self.factorization.fresh_iterations += res.iterations
        if not res.converged:
            raise RuntimeError(f"GMRES did not converge in {self.gmres_maxiter} iterations (lam = {self.lam})")
        return res

    def _solve_raw(self, r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """(u, sigma, GMRES iterations) for right-hand sides (r1, r2), without the volume border.
        A lagged LU whose GMRES does not converge is replaced by a fresh one and the solve redone."""
        n3 = 3 * self.N
        lagged = self.lagged
        applied = []   # M y of every y the operator is applied to (lagged: the solution is their combination)

        def matvec(y):
            u_, s_, w_ = self._solve_P(y[:n3], y[n3:])
            if lagged:
                applied.append(np.concatenate([u_, s_]))
            out = self._apply_P(u_, s_) if lagged else y.copy()   # (a fresh LU: P u_ = y)
            out[:n3] += self._extra(u_)
            return out

        res = self._outer_gmres(matvec, np.concatenate([r1, r2]))
        if res is None:
            return self._solve_raw(r1, r2)
        if lagged:   # the float32 factors make M linear only to rounding: combine, do not reapply
            x = res.weights @ np.array(applied)
            u, sigma = x[:n3], x[n3:]
        else:
            y = res.x
            u, sigma, w = self._solve_P(y[:n3], y[n3:])
        if self.deflate:
            u = self.deflation.recover(u)
        return u, sigma, res.iterations

    def _solve_bordered(self, r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """(u, sigma, GMRES iterations) of the system with the volume border,

            A' (u', sigma) = (r1 + c mu n, r2),   q . u = 0,   u = recover(u'),

        by one GMRES on the bordered operator, right-preconditioned by P^-1 bordered with
        z_n = P^-1 (mu n, 0): M (y, y_c) = M y + c z_n with c = (y_c - g . M y) / (g . z_n),
        g = recover^T q, so that the border row of the preconditioned operator is y_c itself.
        A lagged LU that does not converge is replaced by a fresh one and the solve redone."""
        ops, n3, lagged = self.ops, 3 * self.N, self.lagged
        b_c = self.mu * ops.normals.reshape(-1)
        g = self.deflation.recover_transpose(ops.flux) if self.deflate else ops.flux
        zn_u, zn_s, _ = self._solve_P(b_c, np.zeros(self.N))
        g_zn = g @ zn_u
        applied = []   # the preconditioned vectors (u', sigma, c): the solution is their combination

        def matvec(y):
            u_, s_, _ = self._solve_P(y[:n3], y[n3:-1])
            c = (y[-1] - g @ u_) / g_zn
            u_ += c * zn_u
            s_ = s_ + c * zn_s
            applied.append(np.concatenate([u_, s_, [c]]))
            if lagged:
                out = self._apply_P(u_, s_)
                out[:n3] -= c * b_c
            else:
                out = y[:-1].copy()   # (a fresh LU: P z_n = (mu n, 0), so P u_ - c mu n = y)
            out[:n3] += self._extra(u_)
            return np.concatenate([out, y[-1:]])

        res = self._outer_gmres(matvec, np.concatenate([r1, r2, [0.0]]))
        if res is None:
            return self._solve_bordered(r1, r2)
        x = res.weights @ np.array(applied)
        u, sigma = x[:n3], x[n3:-1]
        if self.deflate:
            u, zn_u = self.deflation.recover(u), self.deflation.recover(zn_u)
        # GMRES leaves q . u at rtol; z_n's share makes it zero to rounding, as the border promises
        share = -np.dot(ops.flux, u) / np.dot(ops.flux, zn_u)
        return u + share * zn_u, sigma + share * zn_s, res.iterations

    def _velocity_and_tension(self, u_inf: np.ndarray, fb: np.ndarray, r2: np.ndarray):
        r1 = np.asarray(u_inf, dtype=float).reshape(-1) - dense_matvec(self.S, fb)
        if self.volume_border:
            return self._solve_bordered(r1, r2)
        return self._solve_raw(r1, r2)
