"""Errors of the solver (the lowest layer: every other layer may raise them)."""
from __future__ import annotations


class SimulationError(RuntimeError):
    """A run that cannot continue: time t, the step dt that failed and the reason."""

    def __init__(self, t: float, dt: float, reason: str) -> None:
        self.t, self.dt, self.reason = float(t), float(dt), reason
        super().__init__(f"simulation stopped at t = {t:.6g} (dt = {dt:.3g}): {reason}")
