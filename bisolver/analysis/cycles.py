"""Flow cycles of a periodic run and detection of the limit cycle.

A run with period P (solver units, P = 1/De for LAOE) is cut into whole cycles
[kP, (k+1)P); each is resampled on a uniform phase grid. The limit cycle is reached at
the first cycle k whose D differs from the previous one by less than ``tol`` everywhere
(max norm), and stays so for the rest of the run.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


class LimitCycleWarning(UserWarning):
    """The run is too short, or has not settled, to tell its limit cycle."""


@dataclass(frozen=True)
class CycleReport:
    """Cycle-to-cycle differences of a periodic signal."""

    period: float
    n_cycles: int              # whole cycles in the run
    changes: np.ndarray        # max |D_k - D_{k-1}| for k = 1..n_cycles-1
    first_settled: int | None  # first cycle index on the limit cycle (None: not reached)
    tol: float

    @property
    def converged(self) -> bool:
        return self.first_settled is not None


def period_of(traj: Any, period: float | None = None) -> float:
    """Flow period: given, or 1/De from the trajectory's attributes."""
    if period is not None:
        if not period > 0:
            raise ValueError(f"period must be > 0, got {period}")
        return float(period)
    attrs = getattr(traj, "attrs", {}) or {}
    De = float(attrs.get("De", 0.0) or 0.0)
    if De <= 0:
        raise ValueError("period: the trajectory has no De > 0 in its attributes; pass period= explicitly")
    return 1.0 / De


def cycle_samples(t: np.ndarray, y: np.ndarray, period: float, n_phase: int = 128) -> np.ndarray:
    """y resampled on ``n_phase`` uniform phases of every whole cycle, shape (n_cycles, n_phase).

    Cycle k spans [t0 + kP, t0 + (k+1)P) with t0 = t[0] rounded up to a whole period.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if len(t) < 2:
        return np.empty((0, n_phase))
    t0 = np.ceil(t[0] / period - 1e-9) * period
    n = int(np.floor((t[-1] - t0) / period + 1e-6))
    if n <= 0:
        return np.empty((0, n_phase))
    phase = np.arange(n_phase) / n_phase
    grid = t0 + (np.arange(n)[:, None] + phase[None, :]) * period
    return np.interp(grid.ravel(), t, y).reshape(n, n_phase)


def limit_cycle(traj: Any, period: float | None = None, tol: float = 5e-3, signal: str = "D") -> CycleReport:
    """Detect the limit cycle of ``traj.<signal>`` (default D) by cycle-to-cycle change < tol."""
    P = period_of(traj, period)
    cyc = cycle_samples(np.asarray(traj.t), np.asarray(getattr(traj, signal)), P)
    n = len(cyc)
    changes = np.max(np.abs(np.diff(cyc, axis=0)), axis=1) if n >= 2 else np.empty(0)
    first = None
    below = changes < tol
    for k in range(len(changes)):
        if below[k:].all():
            first = k + 1
            break
    return CycleReport(period=P, n_cycles=n, changes=changes, first_settled=first, tol=tol)


def last_cycle_window(traj: Any, period: float | None = None, n: int = 1) -> tuple[float, float]:
    """(start, end) times of the last ``n`` whole cycles of the run."""
    P = period_of(traj, period)
    t = np.asarray(traj.t, float)
    t0 = np.ceil(t[0] / P - 1e-9) * P
    k = int(np.floor((t[-1] - t0) / P + 1e-6))
    if k < n:
        raise ValueError(f"the run holds {k} whole cycle(s); {n} needed")
    end = t0 + k * P
    return end - n * P, end
