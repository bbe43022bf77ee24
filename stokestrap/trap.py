"""Closed-loop Stokes trap with a pluggable vesicle-centre model and measurement.

Every control period Ts (default 30 ms, seed paper): measure the centre (true position plus
centroid noise by default), update the Kalman filter, ask the controller for four pressure
commands, which act after the loop latency through the regulators; between control instants
the plant (regulators, cross-slot flow, vesicle centre) is integrated on a fine step dt_sim.
The realised strain rate is compared with eps_x = -eps0 sin(2 pi t / T).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .constants import KT_J, M_PER_UM, MS_PER_S, MU_OUT_PA_S, PSI_PA, UM2_PER_M2
from .control.base import LAOEReference, Observation, PressureLimits
from .control.metrics import compute_metrics
from .control.estimator import EstimatorConfig, TrapEstimator
from .control.model import KPA, TrapModel
from .control.mpc import MPCConfig, MPCController
from .control.pi import FeedforwardController, PIConfig, PIController
from .device.crossslot import CrossSlot
from .device.plant import DevicePlant
from .device.regulator import PressureRegulator
from .vesicle_point import PointVesicle, VesicleCentreModel

CONTROLLERS = ("mpc", "pi", "none")
# Largest experimental eps0: the 0.02-0.40 psi window (net positive, paper's 0.4 psi cap) allows
# 30 * 0.38 / 4 = 2.85 1/s with every port at a bound; 2.5 1/s leaves ~12 % for trapping.
LARGEST_EPS0_PER_S = 2.5
REGULATORS = ("lagged", "ideal")
DT_SIM_S = 0.0005          # plant step (default of TrapConfig.dt_sim_s)
MAX_FINE_STEPS = 20_000_000  # plant steps of one run: its records take ~90 bytes a step (1.8 GB at most)

_NUMBERS = ("period_s", "eps0_per_s", "cycles", "radius_um", "centroid_noise_um", "control_period_s", "latency_s",
            "dt_sim_s", "p_min_pa", "p_max_pa", "rate_limit_pa_per_s", "pressure_noise_pa", "escape_radius_um",
            "settle_s", "viscosity_pa_s")

Sensor = Callable[[float, VesicleCentreModel, np.random.Generator], Optional[np.ndarray]]
"""What the loop measures every control period: sensor(t_s, vesicle, rng) -> the vesicle centre
(m, (2,)) or None for a missed frame (the estimator then predicts)."""
Measurement = Sensor   # the old name of Sensor, kept working (imaging.Measurement is a result)


@dataclass
class NoisyCentroid:
    """Default sensor: the true centre (m) plus Gaussian noise of sigma noise_um per axis."""

    noise_um: float = 0.02

    def __call__(self, t_s: float, vesicle: VesicleCentreModel, rng: np.random.Generator) -> np.ndarray:
        return np.asarray(vesicle.position_m, dtype=float)[:2] + self.noise_um * M_PER_UM * rng.standard_normal(2)


@dataclass
class TrapConfig:
    """Everything run_trap needs (SI at the edges; names carry units).

    period_s: LAOE period T; eps0_per_s: amplitude; cycles: number of periods; radius_um: vesicle
    radius; controller "mpc" | "pi" | "none"; regulators "lagged" | "ideal"; centroid_noise_um:
    1-sigma per axis; control_period_s (<= T/10); latency_s: image-to-actuation delay of the
    loop, an input delay (any value in [0, 10 control_period_s]); dt_sim_s: plant step
    (control_period_s must be a multiple of it); pressures in Pa (base: net positive mean);
    pressure_noise_pa: white noise on each realised pressure, held per control period;
    drift_um_per_s: constant background velocity (slow drift); escape_radius_um; settle_s: time
    the trap holds the vesicle in still fluid before t = 0 (not counted in the metrics).
    """

    period_s: float = 2.0
    eps0_per_s: float = 1.0
    cycles: float = 3.0
    radius_um: float = 10.0
    controller: str = "mpc"
    regulators: str = "lagged"
    centroid_noise_um: float = 0.02
    seed: int = 0
    control_period_s: float = 0.030
    latency_s: float = 0.020
    dt_sim_s: float = DT_SIM_S
    p_min_pa: float = 0.02 * PSI_PA
    p_max_pa: float = 0.40 * PSI_PA
    base_pa: Optional[float] = None
    rate_limit_pa_per_s: float = 2.0 * PSI_PA
    pressure_noise_pa: float = 0.0
    drift_um_per_s: tuple[float, float] = (0.0, 0.0)
    initial_position_um: tuple[float, float] = (0.0, 0.0)
    escape_radius_um: float = 5.0
    settle_s: float = 0.3
    brownian: bool = True
    viscosity_pa_s: float = MU_OUT_PA_S
    mpc: MPCConfig = field(default_factory=MPCConfig)
    pi: PIConfig = field(default_factory=PIConfig)
    estimator: Optional[EstimatorConfig] = None
    regulator: Optional[PressureRegulator] = None    # overrides `regulators` when given

    def __post_init__(self) -> None:
        from .config import show

        def need(cond: bool, name: str, rng: str) -> None:
            if not cond:
                raise ValueError(f"{name}: must be {rng}, got {show(getattr(self, name))}")

        # types first, so that a string or None is named here and not met by math.isfinite below
        for name in _NUMBERS + (("base_pa",) if self.base_pa is not None else ()):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
                raise TypeError(f"{name}: must be a number, got {type(v).__name__} {show(v)}")
            if isinstance(v, int) and abs(v) > 2 ** 53:      # (numpy cannot take it as a number)
                raise ValueError(f"{name}: must be a number of sensible size, got {show(v)}")
        for name in ("drift_um_per_s", "initial_position_um"):
            v = getattr(self, name)
            try:
                ok = len(v) == 2 and all(not isinstance(x, bool) and math.isfinite(x) for x in v)
            except TypeError:
                ok = False
            if not ok:
                raise ValueError(f"{name}: must be two finite numbers (x, y), got {show(v)}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"seed: must be an integer >= 0, got {show(self.seed)}")
        for name in ("controller", "regulators"):
            if not isinstance(getattr(self, name), str):
                raise TypeError(f"{name}: must be a string, got {type(getattr(self, name)).__name__}")
        need(isinstance(self.brownian, (bool, np.bool_)), "brownian", "true or false")
        need(isinstance(self.mpc, MPCConfig), "mpc", "an MPCConfig")
        need(isinstance(self.pi, PIConfig), "pi", "a PIConfig")
        need(math.isfinite(self.period_s) and self.period_s > 0, "period_s", "> 0 s")
        need(math.isfinite(self.eps0_per_s) and self.eps0_per_s >= 0, "eps0_per_s", ">= 0 1/s")
        need(math.isfinite(self.cycles) and 0 < self.cycles <= 1000, "cycles", "in (0, 1000]")
        need(0.1 <= self.radius_um <= 1000, "radius_um", "in [0.1, 1000] um")
        need(self.controller in CONTROLLERS, "controller", f"one of {CONTROLLERS}")
        need(self.regulators in REGULATORS, "regulators", f"one of {REGULATORS}")
        need(0 <= self.centroid_noise_um <= 1000, "centroid_noise_um", "in [0, 1000] um")
        need(0 < self.control_period_s <= self.period_s / 10, "control_period_s",
             f"in (0, period_s/10 = {self.period_s / 10:g}] s (at least 10 updates per LAOE period)")
        need(0 <= self.latency_s <= 10 * self.control_period_s, "latency_s", "in [0, 10 control_period_s] s")
        need(0 < self.dt_sim_s <= self.control_period_s, "dt_sim_s", f"in (0, control_period_s = {self.control_period_s}] s")
        ratio = self.control_period_s / self.dt_sim_s
        need(abs(ratio - round(ratio)) < 1e-6, "dt_sim_s", "a divisor of control_period_s")
        need(self.viscosity_pa_s > 0 and math.isfinite(self.viscosity_pa_s), "viscosity_pa_s", "> 0 Pa s")
        need(0 <= self.pressure_noise_pa <= self.p_max_pa, "pressure_noise_pa", f"in [0, p_max_pa = {self.p_max_pa:.4g}] Pa")
        need(math.isfinite(self.escape_radius_um) and self.escape_radius_um > 0, "escape_radius_um", "a finite radius > 0 um")
        need(0 <= self.settle_s <= 60, "settle_s", "in [0, 60] s")
        need(math.isfinite(self.p_min_pa) and self.p_min_pa >= 0, "p_min_pa", "a finite pressure >= 0 Pa")
        need(math.isfinite(self.p_max_pa) and self.p_max_pa > self.p_min_pa, "p_max_pa", "finite and > p_min_pa")
        need(math.isfinite(self.rate_limit_pa_per_s) and self.rate_limit_pa_per_s > 0, "rate_limit_pa_per_s",
             "a finite rate > 0 Pa/s")
        fine = (self.cycles * self.period_s + self.settle_s) / self.dt_sim_s
        need(fine <= MAX_FINE_STEPS, "cycles", f"such that cycles x period_s + settle_s is at most "
             f"{MAX_FINE_STEPS * self.dt_sim_s:.4g} s ({MAX_FINE_STEPS:.0e} plant steps of dt_sim_s, whose "
             f"records fit in memory; this run would take {fine:.3g})")
        if self.base_pa is None:
            self.base_pa = 0.5 * (self.p_min_pa + self.p_max_pa)
        self.limits = PressureLimits(self.p_min_pa, self.p_max_pa, self.base_pa, self.rate_limit_pa_per_s)
        eps_max = CrossSlot(viscosity_pa_s=self.viscosity_pa_s).max_strain_rate_per_s(self.p_min_pa, self.p_max_pa)
        need(self.eps0_per_s < eps_max, "eps0_per_s",
             f"< {eps_max:.3g} 1/s, the largest strain rate the pressure bounds allow")
        if self.estimator is None:
            # position diffusion: Stokes-Einstein 2D (um^2/s) with a 50 % margin for model error
            two_d = 2 * KT_J / (6 * math.pi * self.viscosity_pa_s * self.radius_um * M_PER_UM) * UM2_PER_M2
            self.estimator = EstimatorConfig(measurement_noise_um=max(self.centroid_noise_um, 1e-3),
                                             position_noise_um2_per_s=1.5 * two_d)


@dataclass(frozen=True, eq=False)
class TrapStep:
    """The record of one control period (positions in um, pressures in Pa).

    t_s: start of the period; position_um: true centre then; measured_um: the sensor's centre
    (NaN, NaN for a missed frame); estimate_um: the Kalman estimate the controller saw;
    command_pa: the four commands; solve_ms: controller time; pressure_pa, eps_x_per_s,
    eps_ref_per_s: realised pressures and strain rate and the LAOE reference at the period's
    last fine step.
    """

    t_s: float
    position_um: np.ndarray
    measured_um: np.ndarray
    estimate_um: np.ndarray
    command_pa: np.ndarray
    solve_ms: float
    pressure_pa: np.ndarray
    eps_x_per_s: float
    eps_ref_per_s: float


STEP_SERIES = ("t_s", "position_um", "measured_um", "estimate_um", "command_pa", "solve_ms")
"""The TrapStep fields that TrapResult keeps as control-step arrays (the rest it keeps per fine step)."""


@dataclass
class TrapResult:
    """Records of one run: control-step arrays (t_s, position_um true/measured/estimated,
    command_pa, solve_ms) and fine-step arrays (t_fine_s, eps_x_per_s, eps_ref_per_s,
    pressure_pa, position_fine_um), plus the metrics dict (computed on t >= 0; the records
    start at -settle_s)."""

    config: TrapConfig
    t_s: np.ndarray
    position_um: np.ndarray
    measured_um: np.ndarray
    estimate_um: np.ndarray
    command_pa: np.ndarray
    solve_ms: np.ndarray
    t_fine_s: np.ndarray
    eps_x_per_s: np.ndarray
    eps_ref_per_s: np.ndarray
    pressure_pa: np.ndarray
    position_fine_um: np.ndarray
    escaped_at_s: Optional[float]
    metrics: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        c, m = self.config, self.metrics
        state = "trapped" if m.get("trapped", self.escaped_at_s is None) else f"ESCAPED at t = {self.escaped_at_s:.3g} s"
        rms = m.get("rms_position_error_um", float("nan"))
        strain = m.get("strain_rate_rel_rms_error", float("nan"))
        return (f"TrapResult({c.controller}, T = {c.period_s:g} s, eps0 = {c.eps0_per_s:g} 1/s, {c.cycles:g} cycles: "
                f"{len(self.t_s)} control steps, {len(self.t_fine_s)} fine steps, {state}, RMS position error "
                f"{rms:.4f} um, strain-rate error {100 * strain:.2f} %)")

    def to_dataframe(self):
        """The control-step records as a ``pandas.DataFrame`` indexed by t_s (position, measured
        and estimated centre as x/y columns in um, the four commands in Pa, solve_ms)."""
        import pandas as pd
        cols = {}
        for name in ("position_um", "measured_um", "estimate_um"):
            for k, axis in enumerate("xy"):
                cols[f"{name[:-3]}_{axis}_um"] = self.__dict__[name][:, k]
        for k, port in enumerate(("left", "right", "bottom", "top")):
            cols[f"command_{port}_pa"] = self.command_pa[:, k]
        cols["solve_ms"] = self.solve_ms
        return pd.DataFrame(cols, index=pd.Index(self.t_s, name="t_s"))


def _make_regulator(cfg: TrapConfig) -> PressureRegulator:
    if cfg.regulator is not None:
        return cfg.regulator
    return PressureRegulator() if cfg.regulators == "lagged" else PressureRegulator.ideal()


def run_trap(period_s: float = 2.0, eps0_per_s: float = 1.0, cycles: float = 3, radius_um: float = 10.0,
             controller: str = "mpc", regulators: str = "lagged", centroid_noise_um: float = 0.02,
             seed: int = 0, *, vesicle: Optional[VesicleCentreModel] = None,
             measure: Optional[Sensor] = None, crossslot: Optional[CrossSlot] = None,
             config: Optional[TrapConfig] = None, on_step: Optional[Callable[[TrapStep], None]] = None,
             **options) -> TrapResult:
    """Run the closed-loop trap; keyword options are TrapConfig fields (see there).

    vesicle: any VesicleCentreModel (default PointVesicle(radius_um)); measure: the Sensor,
    measure(t_s, vesicle, rng) -> centre in m or None (default NoisyCentroid(centroid_noise_um));
    crossslot: the device (default CrossSlot(viscosity_pa_s)); config replaces all scalar
    arguments; on_step(step) is called after every control period with that period's TrapStep,
    e.g. to write it to disk at once. Returns a TrapResult with .metrics.
    """
    cfg = config or TrapConfig(period_s=period_s, eps0_per_s=eps0_per_s, cycles=cycles, radius_um=radius_um,
                               controller=controller, regulators=regulators,
                               centroid_noise_um=centroid_noise_um, seed=seed, **options)
    rng = np.random.default_rng(cfg.seed)
    cs = crossslot or CrossSlot(viscosity_pa_s=cfg.viscosity_pa_s)
    eps_max = cs.max_strain_rate_per_s(cfg.p_min_pa, cfg.p_max_pa)
    if not cfg.eps0_per_s < eps_max:
        raise ValueError(f"eps0_per_s: must be < {eps_max:.3g} 1/s, the largest strain rate this cross-slot "
                         f"reaches within the pressure bounds, got {cfg.eps0_per_s}")
    reg = _make_regulator(cfg)
    Ts, dt = cfg.control_period_s, cfg.dt_sim_s
    sub = int(round(Ts / dt))
    ref = LAOEReference(cfg.eps0_per_s, cfg.period_s)
    lim = cfg.limits
    if vesicle is None:
        vesicle = PointVesicle(radius_um=cfg.radius_um, viscosity_pa_s=cfg.viscosity_pa_s, brownian=cfg.brownian,
                               position_m=np.asarray(cfg.initial_position_um) * M_PER_UM)
    measure = measure or NoisyCentroid(cfg.centroid_noise_um)

    plant = DevicePlant(cs, reg, dt, cfg.latency_s, lim.base_pa, np.asarray(cfg.drift_um_per_s, dtype=float) * M_PER_UM)
    model = TrapModel(cs, reg, Ts, cfg.latency_s)
    s0 = model.rest_state(np.full(4, lim.base_pa), np.asarray(cfg.initial_position_um))
    est = TrapEstimator(model, s0, cfg.estimator)
    if cfg.controller == "mpc":
        ctrl = MPCController(model, ref, lim, cfg.mpc)
    elif cfg.controller == "pi":
        ctrl = PIController(cs, ref, lim, Ts, cfg.pi)
    else:
        ctrl = FeedforwardController(cs, ref, lim, Ts)

    n_pre = int(round(cfg.settle_s / Ts))
    n_steps = int(round(cfg.cycles * cfg.period_s / Ts)) + n_pre
    steps: list[TrapStep] = []
    f_t = np.empty(n_steps * sub)
    f_eps = np.empty(n_steps * sub)
    f_p = np.empty((n_steps * sub, 4))
    f_pos = np.empty((n_steps * sub, 2))
    escaped_at = None
    j = 0
    batched = hasattr(vesicle, "advance_many")
    for k in range(n_steps):
        t = (k - n_pre) * Ts
        z = measure(t, vesicle, rng)
        z_um = None if z is None else np.asarray(z, dtype=float)[:2] / M_PER_UM
        est.update(z_um)
        obs = Observation(t, z_um, est.state.copy(), est.position_um)
        t0 = time.perf_counter()
        u = np.asarray(ctrl.command(t, obs), dtype=float)
        ms = (time.perf_counter() - t0) * MS_PER_S
        est.predict(u / KPA)
        position_um = np.asarray(vesicle.position_m)[:2] / M_PER_UM
        noise = cfg.pressure_noise_pa * rng.standard_normal(4) if cfg.pressure_noise_pa > 0 else 0.0
        if batched:   # the whole control period at once (identical to the per-step loop)
            pbar, eps, U = plant.hold(u, sub, noise)
            f_t[j:j + sub] = t + dt * np.arange(sub)
            f_eps[j:j + sub] = eps
            f_p[j:j + sub] = pbar
            f_pos[j:j + sub] = vesicle.advance_many(t, dt, eps, U, rng) / M_PER_UM
            j += sub
        else:
            for i in range(sub):
                tf = t + i * dt
                pbar, flow = plant.step(u, noise)
                f_t[j] = tf; f_eps[j] = flow.eps_x_per_s; f_p[j] = pbar; f_pos[j] = np.asarray(vesicle.position_m)[:2] / M_PER_UM
                j += 1
                vesicle.advance(tf, dt, flow, rng)
        step = TrapStep(t_s=t, position_um=position_um,
                        measured_um=z_um if z_um is not None else np.full(2, np.nan), estimate_um=obs.position_um,
                        command_pa=u, solve_ms=getattr(ctrl, "last_solve_ms", ms), pressure_pa=f_p[j - 1].copy(),
                        eps_x_per_s=f_eps[j - 1], eps_ref_per_s=float(ref.eps_x(f_t[j - 1])))
        steps.append(step)
        if on_step is not None:
            on_step(step)
        if escaped_at is None and np.hypot(*(np.asarray(vesicle.position_m)[:2] / M_PER_UM)) > cfg.escape_radius_um:
            escaped_at = t + Ts
            break
    per_step = {name: np.array([getattr(st, name) for st in steps], dtype=float) for name in STEP_SERIES}
    res = TrapResult(cfg, **per_step, t_fine_s=f_t[:j], eps_x_per_s=f_eps[:j], eps_ref_per_s=ref.eps_x(f_t[:j]),
                     pressure_pa=f_p[:j], position_fine_um=f_pos[:j], escaped_at_s=escaped_at)
    res.metrics = compute_metrics(res, ctrl)
    return res
