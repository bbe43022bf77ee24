"""The device as the loop sees it: four regulators (with the loop latency as input delay)
feeding the cross-slot, advanced on a fine time step.

step(u) holds the commands u (Pa) for one fine step dt and returns the step-mean effective
pressures (Pa) and the local flow they drive (plus an optional background drift velocity).
"""
from __future__ import annotations

import numpy as np

from .crossslot import CrossSlot, FlowState
from .regulator import PressureRegulator


class DevicePlant:
    """Regulators + cross-slot on a fine step dt_s (s); commands act after latency_s (s)."""

    def __init__(self, crossslot: CrossSlot, regulator: PressureRegulator, dt_s: float, latency_s: float,
                 initial_pa: float, drift_m_per_s=(0.0, 0.0)) -> None:
        self.cs = crossslot
        self.sys = regulator.discrete(dt_s, latency_s)
        self.dt_s = dt_s
        self.xi = np.tile(self.sys.steady_state(np.array([initial_pa]))[:, None], (1, 4))   # (n, 4)
        self._g = crossslot.strain_gain
        self._G = crossslot.translation_gain
        self._drift = np.asarray(drift_m_per_s, dtype=float)

    def step(self, u_pa: np.ndarray, offset_pa=0.0) -> tuple[np.ndarray, FlowState]:
        """Advance one fine step with commands u_pa (4,); offset_pa is added to the realised
        pressures (noise). Returns (step-mean pressures in Pa, FlowState)."""
        u = np.asarray(u_pa, dtype=float)
        pbar = (self.sys.Cavg @ self.xi)[0] + self.sys.Davg[0, 0] * u + offset_pa
        self.xi = self.sys.Ad @ self.xi + self.sys.Bd @ u[None, :]
        return pbar, FlowState(float(self._g @ pbar), self._G @ pbar + self._drift)
