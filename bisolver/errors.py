"""Errors of the solver (the lowest layer: every other layer may raise them)."""
from __future__ import annotations


class SimulationError(RuntimeError):
    """A run that cannot continue: time t, the step dt that failed and the reason."""

    def __init__(self, t: float, dt: float, reason: str) -> None:
        self.t, self.dt, self.reason = float(t), float(dt), reason
        super().__init__(f"simulation stopped at t = {t:.6g} (dt = {dt:.3g}): {reason}")


def short_repr(value: object, limit: int = 80) -> str:
    """A value for an error message: its repr cut to ``limit`` characters (a huge or deeply
    nested value must not fill the message, nor fail in repr)."""
    import reprlib
    r = reprlib.Repr()
    r.maxlevel, r.maxstring, r.maxother, r.maxlong = 3, limit, limit, limit
    try:
        return r.repr(value)
    except Exception:   # a repr that fails
        return f"<{type(value).__name__}>"
