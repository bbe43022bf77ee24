"""Four-port cross-slot: reservoir pressures -> port flows -> strain rate and translation.

Ports in the order (left, right, bottom, top) = (-x, +x, -y, +y). Each port reaches the
centre node through tubing (Poiseuille, R = 8 mu L / (pi r^4)) and a channel arm of width w,
depth h (R = 12 mu L / (w h^3 (1 - 0.63 h/w))). Kirchhoff at the centre node gives the port
inflows Q_i = (p_i - p_c) / R_i with p_c = sum(p_i/R_i) / sum(1/R_i), sum Q_i = 0.

Near the centre the flow is a planar stagnation-point flow plus a uniform translation,

    u = eps_x x + U_x,   v = -eps_x y + U_y,

with eps_x = -c_e qbar_x / (w/2) with qbar_x = (Q_L + Q_R) / (2 w h) the mean inflow
velocity of the x arms (inflow along x compresses x), and U_x = c_t (Q_L - Q_R) / (2 w h),
U_y = c_t (Q_B - Q_T) / (2 w h): the imbalance within a pair streams through the centre.
c_t = 1.5 is the Hele-Shaw mid-plane factor; c_e (~0.94 for the defaults) is calibrated so that the paper's step
(inlet pair 0 -> 4 psi, outlet pair at 0) gives |eps| = 30 1/s with a fluid of
calibration_viscosity_pa_s (0.030 Pa s); another viscosity scales all flows by mu_cal / mu. Everything is linear in p;
the arms are taken identical, so p_c is the mean port pressure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..constants import MU_OUT_PA_S, PSI_PA

PORTS = ("left", "right", "bottom", "top")


@dataclass(frozen=True)
class FlowState:
    """Local linear flow near the centre: u = diag(eps_x, -eps_x) x + U (SI: 1/s, m/s)."""

    eps_x_per_s: float
    translation_m_per_s: np.ndarray

    def velocity_at(self, x_m: np.ndarray) -> np.ndarray:
        """Velocity (m/s) at in-plane position(s) x_m (..., 2) in metres."""
        x = np.asarray(x_m, dtype=float)
        g = np.array([self.eps_x_per_s, -self.eps_x_per_s])
        return g * x[..., :2] + self.translation_m_per_s

    def velocity_gradient(self) -> np.ndarray:
        """grad u (3, 3) in 1/s: diag(eps_x, -eps_x, 0) (planar extension)."""
        return np.diag([self.eps_x_per_s, -self.eps_x_per_s, 0.0])

    @property
    def stagnation_point_m(self) -> np.ndarray:
        """Where u = 0 (m); infinite when eps_x = 0 and U != 0."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return -self.translation_m_per_s / np.array([self.eps_x_per_s, -self.eps_x_per_s])


def _positive(name: str, value: float, lo: float = 0.0, hi: float = math.inf) -> None:
    if not (lo < value < hi) or not math.isfinite(value):
        raise ValueError(f"{name}: must be in ({lo}, {hi}), got {value}")


@dataclass
class CrossSlot:
    """Cross-slot device (SI). Defaults: 300 um x 100 um channels, 5 mm arms, 0.3 m of
    127 um-radius tubing per port, mu = 0.030 Pa s; calibrated to 30 1/s for a 4 psi step."""

    width_m: float = 300e-6
    depth_m: float = 100e-6
    arm_length_m: float = 5e-3
    tubing_length_m: float = 0.30
    tubing_radius_m: float = 127e-6
    viscosity_pa_s: float = MU_OUT_PA_S
    calibration_step_pa: float = 4.0 * PSI_PA
    calibration_viscosity_pa_s: float = MU_OUT_PA_S
    calibration_strain_per_s: float = 30.0
    translation_factor: float = 1.5
    strain_factor: float = field(init=False, default=float("nan"))

    def __post_init__(self) -> None:
        _positive("width_m", self.width_m, 0.0, 0.1)
        _positive("depth_m", self.depth_m, 0.0, self.width_m * (1 + 1e-12))
        _positive("arm_length_m", self.arm_length_m, 0.0, 10.0)
        _positive("tubing_length_m", self.tubing_length_m, -1e-300, 100.0)
        _positive("tubing_radius_m", self.tubing_radius_m, 0.0, 0.01)
        _positive("viscosity_pa_s", self.viscosity_pa_s, 0.0, 1e3)
        _positive("calibration_step_pa", self.calibration_step_pa, 0.0, 1e6)
        _positive("calibration_viscosity_pa_s", self.calibration_viscosity_pa_s, 0.0, 1e3)
        _positive("calibration_strain_per_s", self.calibration_strain_per_s, 0.0, 1e5)
        _positive("translation_factor", self.translation_factor, 0.0, 10.0)
        self.strain_factor = 1.0
        step = np.array([1.0, 1.0, 0.0, 0.0]) * self.calibration_step_pa
        # the PTV calibration was made on this device with a fluid of calibration_viscosity_pa_s:
        # flows (and so eps) scale as 1 / viscosity from there
        raw = abs(self._eps_raw(step)) * self.viscosity_pa_s / self.calibration_viscosity_pa_s
        self.strain_factor = self.calibration_strain_per_s / raw

    # --- hydraulic network --------------------------------------------------------------
    @property
    def arm_resistance_pa_s_per_m3(self) -> float:
        """Tubing plus channel arm resistance of one port (Pa s / m^3)."""
        mu, w, h = self.viscosity_pa_s, self.width_m, self.depth_m
        r_tube = 8.0 * mu * self.tubing_length_m / (math.pi * self.tubing_radius_m ** 4)
        r_chan = 12.0 * mu * self.arm_length_m / (w * h ** 3 * (1.0 - 0.63 * h / w))
        return r_tube + r_chan

    def port_flows_m3_per_s(self, pressures_pa) -> np.ndarray:
        """Inflow at each port (left, right, bottom, top), m^3/s; they sum to zero."""
        p = np.asarray(pressures_pa, dtype=float)
        R = self.arm_resistance_pa_s_per_m3
        pc = p.mean(axis=-1, keepdims=True)         # equal arms: centre node pressure = mean
        return (p - pc) / R

    # --- near-centre flow -----------------------------------------------------------------
    def _eps_raw(self, p: np.ndarray) -> np.ndarray:
        Q = self.port_flows_m3_per_s(p)
        qbar_x = (Q[..., 0] + Q[..., 1]) / (2.0 * self.width_m * self.depth_m)
        return -self.strain_factor * qbar_x / (0.5 * self.width_m)

    def strain_rate_per_s(self, pressures_pa) -> np.ndarray:
        """eps_x = du/dx at the centre (1/s); negative when the x pair is the inlet."""
        return self._eps_raw(np.asarray(pressures_pa, dtype=float))

    def translation_m_per_s(self, pressures_pa) -> np.ndarray:
        """Uniform translation (U_x, U_y) of the centre region (m/s)."""
        Q = self.port_flows_m3_per_s(pressures_pa)
        s = self.translation_factor / (2.0 * self.width_m * self.depth_m)
        return np.stack([s * (Q[..., 0] - Q[..., 1]), s * (Q[..., 2] - Q[..., 3])], axis=-1)

    def flow(self, pressures_pa) -> FlowState:
        """Local flow for one set of four pressures (Pa)."""
        p = np.asarray(pressures_pa, dtype=float)
        return FlowState(float(self.strain_rate_per_s(p)), self.translation_m_per_s(p))

    # --- linear maps, for controllers -------------------------------------------------------
    @property
    def strain_gain(self) -> np.ndarray:
        """g (4,) with eps_x = g . p  (1/s per Pa)."""
        return np.array([self.strain_rate_per_s(e) for e in np.eye(4)])

    @property
    def translation_gain(self) -> np.ndarray:
        """G (2, 4) with U = G p  (m/s per Pa)."""
        return np.stack([self.translation_m_per_s(e) for e in np.eye(4)], axis=1)

    def pressures_for(self, eps_x_per_s: float, translation_m_per_s=(0.0, 0.0), mean_pa: float = 0.0) -> np.ndarray:
        """The four pressures (Pa) with mean mean_pa realising eps_x and U (inverse of the maps)."""
        M = np.vstack([self.strain_gain, self.translation_gain, np.full(4, 0.25)])
        rhs = np.concatenate([[eps_x_per_s], np.asarray(translation_m_per_s, float), [mean_pa]])
        return np.linalg.solve(M, rhs)

    def max_strain_rate_per_s(self, p_min_pa: float, p_max_pa: float) -> float:
        """Largest |eps_x| with every port pressure in [p_min, p_max] (no translation)."""
        if not p_max_pa > p_min_pa:
            raise ValueError(f"p_max_pa: must exceed p_min_pa = {p_min_pa}, got {p_max_pa}")
        p = np.array([p_max_pa, p_max_pa, p_min_pa, p_min_pa])
        return float(abs(self.strain_rate_per_s(p)))
