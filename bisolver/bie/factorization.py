"""Factorisations of the reduced membrane system and the policy for reusing them.

A time step solves one dense reduced system (``membrane_solver``); its LU costs O(N^3), so an
LU is reused for several steps as the preconditioner of GMRES on the current (matrix-free)
system, and rebuilt when it no longer serves (``reusable_factorization``). The constants are
measured (docs/solver.md).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg as sla

LAGGED_MAXITER = 20
LAGGED_RTOL = 1e-6     # true relative residual of the lagged solves: D and N1 as with 1e-8, fewer iterations
LAGGED_DT_RATIO = 2.5  # an LU preconditions solves whose implicit dt is within this factor of its own
                       # (fewer LUs for slightly more iterations; both measured in docs/history.md)


@dataclass
class Factorization:
    """LU factors of the reduced system at one shape, reusable as a preconditioner at nearby
    shapes with the same N, mu and (within a factor LAGGED_DT_RATIO) the same implicit step.

    ``lu`` (LAPACK's packed factors and pivots, double) solves directly; ``lu_single``, the
    same factors rounded to float32, preconditions: a lagged LU is an approximation of the
    current matrix anyway, and the single-precision triangular solves stream half the
    memory (docs/solver.md, "Precision")."""

    lu: tuple
    dt: float
    mu: float
    N: int
    history: list = field(default_factory=list)   # [(t, z)]: the latest reduced solutions, oldest first
    lu_single: tuple | None = None
    border_row: tuple | None = None   # (Nm^T S^T q, T^T S^T q) at the LU's shape: the volume row's
                                      # d(q . S y)/dw (per unit dt) and d/dsigma, for the preconditioner
    fresh_iterations: int = 0   # GMRES iterations of the solves at the LU's own shape (lam != 1; 0: direct)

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
        (the reduced unknowns are smooth in time: O(dt^3) off, fewer GMRES iterations than
        linear), linear through two, else the last one."""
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


REFACTOR_ITERATIONS = 12  # lagged GMRES iterations (beyond the fresh LU's) above which the next step refactorises


def reusable_factorization(previous: Any, steps: int, every: int, lagged_iterations: int) -> Any:
    """The last LU (``previous``), to precondition this step's solve, unless a fresh one is due:
    every ``every`` steps (at step counts divisible by it, so checkpoints coincide with fresh LUs
    and a resumed run repeats the original), or when the last step's lagged solves needed more
    than REFACTOR_ITERATIONS GMRES iterations beyond those of the solves at the LU's own shape
    (``Factorization.fresh_iterations``: 0 for lam = 1, whose fresh LU solves directly; the
    outer GMRES of lam != 1 iterates with a fresh LU too): the shape has moved too far from the LU's."""
    if every <= 1 or steps % every == 0:
        return None
    if previous is not None and lagged_iterations > REFACTOR_ITERATIONS + previous.fresh_iterations:
        return None
    return previous
