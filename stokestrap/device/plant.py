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
        self._hold_n = -1

    def _hold_maps(self, n: int) -> None:
        """P_i = Cavg Ad^i and Q_i = Cavg sum_{m<i} Ad^m Bd + Davg for i < n; Ad^n; sum_{m<n} Ad^m Bd."""
        Ad, Bd, Cavg, Davg = self.sys.Ad, self.sys.Bd, self.sys.Cavg, self.sys.Davg
        k = Ad.shape[0]
        P = np.empty((n, k))
        Q = np.empty(n)
        Apow = np.eye(k)
        Bsum = np.zeros((k, 1))
        for i in range(n):
            P[i] = (Cavg @ Apow)[0]
            Q[i] = (Cavg @ Bsum)[0, 0] + Davg[0, 0]
            Bsum = Ad @ Bsum + Bd
            Apow = Ad @ Apow
        self._hold = (P, Q, Apow, Bsum)
        self._hold_n = n

    def hold(self, u_pa: np.ndarray, n: int, offset_pa=0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hold the commands u_pa (4,) for n fine steps at once (the same as n calls of step).

        Returns step-mean pressures (n, 4) in Pa, eps_x (n,) in 1/s and translations (n, 2) in m/s.
        """
        if n != self._hold_n:
            self._hold_maps(n)
        P, Q, An, Bn = self._hold
        u = np.asarray(u_pa, dtype=float)
        pbar = P @ self.xi + Q[:, None] * u[None, :] + offset_pa          # (n, 4)
        self.xi = An @ self.xi + Bn @ u[None, :]
        return pbar, pbar @ self._g, pbar @ self._G.T + self._drift

    def step(self, u_pa: np.ndarray, offset_pa=0.0) -> tuple[np.ndarray, FlowState]:
        """Advance one fine step with commands u_pa (4,); offset_pa is added to the realised
        pressures (noise). Returns (step-mean pressures in Pa, FlowState)."""
        u = np.asarray(u_pa, dtype=float)
        pbar = (self.sys.Cavg @ self.xi)[0] + self.sys.Davg[0, 0] * u + offset_pa
        self.xi = self.sys.Ad @ self.xi + self.sys.Bd @ u[None, :]
        return pbar, FlowState(float(self._g @ pbar), self._G @ pbar + self._drift)
