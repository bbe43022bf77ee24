"""What every trap controller sees and returns, the bounds it must respect, and the LAOE
strain-rate reference.

controller.command(t_s, obs) -> four pressure commands in Pa (left, right, bottom, top),
within PressureLimits.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Protocol

import numpy as np


@dataclass(frozen=True)
class LAOEReference:
    """eps_x(t) = -eps0 sin(2 pi t / T) for t >= 0 and 0 before (1/s; the trap holds the vesicle
    in still fluid before the oscillation starts); x is compressional in the first half cycle."""

    eps0_per_s: float
    period_s: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.eps0_per_s) and self.eps0_per_s >= 0):
            raise ValueError(f"eps0_per_s: must be >= 0 1/s, got {self.eps0_per_s}")
        if not (math.isfinite(self.period_s) and self.period_s > 0):
            raise ValueError(f"period_s: must be > 0 s, got {self.period_s}")

    @property
    def omega(self) -> float:
        return 2.0 * math.pi / self.period_s

    def eps_x(self, t_s) -> np.ndarray:
        """Instantaneous reference eps_x (1/s)."""
        t = np.asarray(t_s, dtype=float)
        return np.where(t >= 0, -self.eps0_per_s * np.sin(self.omega * t), 0.0)

    def mean_eps_x(self, t_s, dt_s: float) -> np.ndarray:
        """Mean of eps_x over [t, t + dt] (1/s), analytic."""
        t = np.asarray(t_s, dtype=float)
        w = self.omega
        F = lambda tt: np.cos(w * np.maximum(tt, 0.0)) - 1.0     # (w / eps0) int_0^tt eps_x
        return self.eps0_per_s * (F(t + dt_s) - F(t)) / (w * dt_s)


@dataclass
class PressureLimits:
    """Port pressure bounds and slew limit (Pa, Pa/s); base_pa is the net positive mean."""

    p_min_pa: float
    p_max_pa: float
    base_pa: float
    rate_limit_pa_per_s: float

    def __post_init__(self) -> None:
        if not (np.isfinite(self.p_min_pa) and self.p_min_pa > 0):
            raise ValueError(f"p_min_pa: must be > 0 Pa (net positive pressure), got {self.p_min_pa}")
        if not (np.isfinite(self.p_max_pa) and self.p_max_pa > self.p_min_pa):
            raise ValueError(f"p_max_pa: must exceed p_min_pa = {self.p_min_pa} Pa, got {self.p_max_pa}")
        if not self.p_min_pa < self.base_pa < self.p_max_pa:
            raise ValueError(f"base_pa: must be in ({self.p_min_pa}, {self.p_max_pa}) Pa, got {self.base_pa}")
        if not self.rate_limit_pa_per_s > 0:
            raise ValueError(f"rate_limit_pa_per_s: must be > 0 Pa/s, got {self.rate_limit_pa_per_s}")

    def clip(self, p: np.ndarray, p_prev: np.ndarray, Ts: float) -> np.ndarray:
        """p (Pa) moved at most rate_limit_pa_per_s * Ts from p_prev, then clipped to [p_min, p_max]."""
        step = self.rate_limit_pa_per_s * Ts
        p = np.clip(p, p_prev - step, p_prev + step)
        return np.clip(p, self.p_min_pa, self.p_max_pa)


@dataclass(frozen=True)
class Observation:
    """Input of a controller at time t_s: the raw measurement (um, None if missed) and the
    estimator's state (model units, see control.model) with its position in um."""

    t_s: float
    measured_um: Optional[np.ndarray]
    state: np.ndarray
    position_um: np.ndarray


class Controller(Protocol):
    """A trap controller: four pressure commands (Pa) from an observation."""

    name: str

    def command(self, t_s: float, obs: Observation) -> np.ndarray: ...
