"""The membrane solve for a viscosity contrast (lam != 1): GMRES on the deflated equation.

The second-kind equation L u + S [[f]] = u_inf, L = (1+lam)/2 I - (1-lam) K, is solved by
GMRES on the right-preconditioned system A P^-1, P the lam = 1-type direct solve with mu I in
place of L (``membrane_solver``), and the double layer Wielandt-deflated (``layer_potentials.
Deflation``: rigid modes, eigenvalue 1 -> mu, and the normal mode, lam -> mu, mu = (1+lam)/2),
so that the iterations do not grow with lam (measured in tests/test_membrane.py). The volume
border is the response to a uniform normal velocity, a second solve, added so that the
discrete volume rate vanishes.
"""
from __future__ import annotations

import numpy as np

from . import krylov
from .dense import dense_matvec
from .layer_potentials import Deflation
from .membrane_operators import MembraneOperators
from .membrane_solver import MembraneSolver


class ContrastMembraneSolver(MembraneSolver):
    """``MembraneSolver`` for lam != 1: GMRES on A P^-1 with the deflated double layer K."""

    def __init__(self, S: np.ndarray, K: np.ndarray | None, lam: float, ops: MembraneOperators,
                 v: np.ndarray, dt_implicit: float = 0.0, deflate: bool = True, gmres_rtol: float = 1e-9,
                 gmres_maxiter: int = 100, volume_border: bool = True) -> None:
        if K is None:
            raise ValueError("the double layer K is needed for lam != 1")
        super().__init__(S, K, lam, ops, v, dt_implicit, deflate, gmres_rtol, gmres_maxiter, volume_border)
        self.deflation = Deflation.at(v, ops.weights, ops.normals, self.lam)
        self._flux_cache: tuple[np.ndarray, np.ndarray] | None = None

    def _extra(self, u: np.ndarray) -> np.ndarray:
        """(A - P) u: the double layer and the deflation terms."""
        out = -(1.0 - self.lam) * (self.K @ u)
        if self.deflate:
            self.deflation.add_to(out, u)
        return out

    def _solve_raw(self, r1: np.ndarray, r2: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
        """(u, sigma, GMRES iterations) for right-hand sides (r1, r2), without the volume border."""
        n3 = 3 * self.N

        def matvec(y):
            u_, s_, w_ = self._solve_P(y[:n3], y[n3:])
            out = y.copy()
            out[:n3] += self._extra(u_)
            return out

        res = krylov.gmres(matvec, np.concatenate([r1, r2]), rtol=self.gmres_rtol, maxiter=self.gmres_maxiter)
        if not res.converged:
            raise RuntimeError(f"GMRES did not converge in {self.gmres_maxiter} iterations (lam = {self.lam})")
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
