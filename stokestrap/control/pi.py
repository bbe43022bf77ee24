"""Baseline controllers: strain-rate feedforward only ("none"), and feedforward plus a
proportional-integral position feedback ("pi"), as in the earlier hydrodynamic trap.

Both command p = P^{-1}(eps_ref(t + lead), U_des, p_base): the four pressures with mean p_base
that realise the reference strain rate and the desired translation in steady state
(CrossSlot.pressures_for), clipped to [p_min, p_max] and to the rate limit. The PI law is
U_des = -(k_p e + k_i int e dt) per axis on the measured position error e (m, m/s).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..constants import M_PER_UM, UM_PER_M
from ..device.crossslot import CrossSlot
from .base import LAOEReference, Observation, PressureLimits


@dataclass
class PIConfig:
    """k_p (1/s) and k_i (1/s^2) of the position loop; lead_s: feedforward preview (s)."""

    k_p_per_s: float = 6.0
    k_i_per_s2: float = 6.0
    lead_s: float = 0.0

    def __post_init__(self) -> None:
        if not self.k_p_per_s >= 0:
            raise ValueError(f"k_p_per_s: must be >= 0 1/s, got {self.k_p_per_s}")
        if not self.k_i_per_s2 >= 0:
            raise ValueError(f"k_i_per_s2: must be >= 0 1/s^2, got {self.k_i_per_s2}")
        if not 0 <= self.lead_s <= 1.0:
            raise ValueError(f"lead_s: must be in [0, 1] s, got {self.lead_s}")


class FeedforwardController:
    """Strain-rate feedforward, no position feedback (controller="none")."""

    name = "none"

    def __init__(self, crossslot: CrossSlot, reference: LAOEReference, limits: PressureLimits,
                 Ts_s: float, lead_s: float = 0.0) -> None:
        self.cs, self.ref, self.lim, self.Ts, self.lead = crossslot, reference, limits, Ts_s, lead_s
        self.p_prev = np.full(4, limits.base_pa)

    def desired_translation_m_per_s(self, t_s: float, obs: Observation) -> np.ndarray:
        return np.zeros(2)

    def command(self, t_s: float, obs: Observation) -> np.ndarray:
        U = self.desired_translation_m_per_s(t_s, obs)
        eps = float(self.ref.eps_x(t_s + self.lead))
        p = self.cs.pressures_for(eps, U, self.lim.base_pa)
        p = self.lim.clip(p, self.p_prev, self.Ts)
        self.p_prev = p
        return p


class PIController(FeedforwardController):
    """Feedforward plus PI position feedback on the raw measurement (falls back to the
    estimate on a missed frame); anti-windup by freezing the integral while saturated."""

    name = "pi"

    def __init__(self, crossslot: CrossSlot, reference: LAOEReference, limits: PressureLimits,
                 Ts_s: float, cfg: PIConfig = PIConfig(), target_um=(0.0, 0.0)) -> None:
        super().__init__(crossslot, reference, limits, Ts_s, cfg.lead_s)
        self.cfg = cfg
        self.target = np.asarray(target_um, dtype=float)
        self.integral = np.zeros(2)          # um s
        self._u_max = 0.5 * (limits.p_max_pa - limits.p_min_pa) * np.abs(crossslot.translation_gain[0, 0]) * UM_PER_M

    def to_control(self):
        """The PI position loop as a discrete-time python-control ``StateSpace`` on the control
        period, exactly as ``command`` computes it away from the pressure bounds and slew
        limit: inputs the measured centre minus the target (x, y in um), outputs the four
        pressures (Pa: left, right, bottom, top) added to the strain feedforward, states the
        error integrals (um s). Needs python-control (``pip install stokestrap[control]``)."""
        from ..device.lti import import_control
        ct = import_control()
        M = np.vstack([self.cs.strain_gain, self.cs.translation_gain, np.full(4, 0.25)])
        K = np.linalg.inv(M)[:, 1:3] * M_PER_UM          # Pa per (um/s) of desired translation
        kp, ki = self.cfg.k_p_per_s, self.cfg.k_i_per_s2
        return ct.ss(np.eye(2), self.Ts * np.eye(2), -ki * K, -kp * K, self.Ts, name="pi",
                     inputs=["error_x_um", "error_y_um"],
                     outputs=[f"pressure_{p}_pa" for p in ("left", "right", "bottom", "top")],
                     states=["integral_x_um_s", "integral_y_um_s"])

    def desired_translation_m_per_s(self, t_s: float, obs: Observation) -> np.ndarray:
        pos = obs.measured_um if obs.measured_um is not None else obs.position_um
        e = np.asarray(pos, dtype=float) - self.target
        U = -(self.cfg.k_p_per_s * e + self.cfg.k_i_per_s2 * self.integral)   # um/s
        if np.all(np.abs(U) < self._u_max):
            self.integral += e * self.Ts
        return U * M_PER_UM
