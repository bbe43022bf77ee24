"""The membrane solve for a viscosity contrast (lam != 1): GMRES on the deflated equation.

The second-kind equation L u + S [[f]] = u_inf, L = (1+lam)/2 I - (1-lam) K, is solved by
GMRES on the right-preconditioned system A P^-1, P the lam = 1-type direct solve with mu I in
place of L (``membrane_solver``), and the double layer Wielandt-deflated (``layer_potentials.
Deflation``: rigid modes, eigenvalue 1 -> mu, and the normal mode, lam -> mu, mu = (1+lam)/2),
so that the iterations do not grow with lam (measured in tests/test_membrane.py). The volume
border is the response to a uniform normal velocity, a second solve, added so that the
discrete volume rate vanishes.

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
        self._flux_cache: tuple[np.ndarray, np.ndarray] | None = None

    def _extra(self, u: np.ndarray) -> np.ndarray:
        """(A - P) u: the double layer and the deflation terms."""
        out = -(1.0 - self.lam) * (self.K @ u)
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

        maxiter = min(self.gmres_maxiter, LAGGED_CONTRAST_MAXITER) if lagged else self.gmres_maxiter
        res = krylov.gmres(matvec, np.concatenate([r1, r2]), rtol=self.gmres_rtol, maxiter=maxiter)
        if lagged:
            self.lagged_iterations += res.iterations
            if not res.converged:   # the old factorisation is too far from this shape: refactorise
                self.lagged = False
                self.factorization = self._factorise()
                return self._solve_raw(r1, r2)
        else:
            self.factorization.fresh_iterations += res.iterations
        if not res.converged:
            raise RuntimeError(f"GMRES did not converge in {self.gmres_maxiter} iterations (lam = {self.lam})")
        if lagged:   # the float32 factors make M linear only to rounding: combine, do not reapply
            x = res.weights @ np.array(applied)
            u, sigma = x[:n3], x[n3:]
        else:
            y = res.x
            u, sigma, w = self._solve_P(y[:n3], y[n3:])
        if self.deflate:
            u = self.deflation.recover(u)
        return u, sigma, res.iterations

    def _flux_response(self) -> tuple[np.ndarray, np.ndarray]:
        """(u1, sigma1) solving the system with right-hand side mu n (no traction), cached."""
        if self._flux_cache is None:
            u1, s1, _ = self._solve_raw(self.mu * self.ops.normals.reshape(-1), np.zeros(self.N))
            self._flux_cache = (u1, s1)
        return self._flux_cache

    def _velocity_and_tension(self, u_inf: np.ndarray, fb: np.ndarray, r2: np.ndarray):
        r1 = np.asarray(u_inf, dtype=float).reshape(-1) - dense_matvec(self.S, fb)
        u, sigma, its = self._solve_raw(r1, r2)
        if self.volume_border:
            # exact discrete volume constraint: add c times the response to a uniform normal
            # velocity (the flux mode that S n = 0 leaves to discretisation error)
            u1, s1 = self._flux_response()
            q = self.ops.flux
            c = -np.dot(q, u) / np.dot(q, u1)
            u, sigma = u + c * u1, sigma + c * s1
        return u, sigma, its
