"""Closed-loop trap with a point vesicle: open-loop escape, trapping under LAOE, bad input."""
from __future__ import annotations

import numpy as np
import pytest

import stokestrap
import stokestrap.constants
from stokestrap.control.metrics import fundamental
from stokestrap.device.crossslot import FlowState
from stokestrap.trap import LARGEST_EPS0_PER_S, STEP_SERIES, NoisyCentroid, TrapConfig, TrapStep, run_trap
from stokestrap.vesicle_point import PointVesicle

EPS0 = LARGEST_EPS0_PER_S


def test_point_vesicle_brownian_increments_follow_stokes_einstein():
    v = PointVesicle(radius_um=10.0)
    D = v.diffusivity_m2_per_s
    assert D == pytest.approx(1.380649e-23 * 295.15 / (6 * np.pi * 0.030 * 10e-6))
    rng = np.random.default_rng(0)
    dt, n = 0.01, 20000
    still = FlowState(0.0, np.zeros(2))
    xs = np.empty((n, 2))
    for i in range(n):
        v.advance(0.0, dt, still, rng)
        xs[i] = v.position_m
    inc = np.diff(xs, axis=0)
    assert np.var(inc) == pytest.approx(2 * D * dt, rel=0.04)      # 4 sigma of the estimate


def test_point_vesicle_advection_is_exact_in_a_linear_flow():
    v = PointVesicle(brownian=False, position_m=np.array([2e-6, 1e-6]))
    flow = FlowState(-3.0, np.array([1e-6, 0.0]))
    for _ in range(100):
        v.advance(0.0, 1e-3, flow, np.random.default_rng(0))
    # x' = -3 x + U: x(t) = xs + (x0 - xs) e^{-3t}, xs = U/3; y' = 3 y
    t = 0.1
    assert v.position_m[0] == pytest.approx(1e-6 / 3 + (2e-6 - 1e-6 / 3) * np.exp(-3 * t), rel=1e-12)
    assert v.position_m[1] == pytest.approx(1e-6 * np.exp(3 * t), rel=1e-12)


def test_open_loop_vesicle_escapes_at_the_predicted_exponential_rate():
    """No position feedback, strain-rate feedforward only: y grows as
    y0 exp(int eps_y dt) = y0 exp(eps0/w (1 - cos w(t - delta))), delta = latency + Ts/2."""
    T, y0 = 15.0, 0.01
    res = run_trap(period_s=T, eps0_per_s=EPS0, cycles=1, controller="none", regulators="ideal",
                   brownian=False, initial_position_um=(0.0, y0), centroid_noise_um=0.0)
    cfg = res.config
    assert not res.metrics["trapped"] and res.metrics["escape_events"] == 1
    w = 2 * np.pi / T
    delta = cfg.latency_s + cfg.control_period_s / 2
    t = res.t_fine_s
    sel = (t > 1.0) & (np.abs(res.position_fine_um[:, 1]) < cfg.escape_radius_um)
    growth = np.log(res.position_fine_um[sel, 1] / y0)
    predicted = EPS0 / w * (1 - np.cos(w * (t[sel] - delta)))
    assert np.max(np.abs(growth / predicted - 1)) < 0.01
    # escape time: ln(r_esc / y0) = eps0/w (1 - cos w (t - delta)), within one control period
    t_esc = delta + np.arccos(1 - np.log(cfg.escape_radius_um / y0) * w / EPS0) / w
    assert abs(res.metrics["escaped_at_s"] - t_esc) <= cfg.control_period_s + 1e-9
    # the compressional axis: x stays at 0 without noise
    assert np.max(np.abs(res.position_fine_um[:, 0])) < 1e-9   # round-off translation only


def test_feedforward_strain_lag_matches_the_regulator_frequency_response():
    """Without preview the realised eps lags by the regulators' G(jw), the loop latency and
    the zero-order hold (e^{-jwTs/2} sinc(w Ts/2)): amplitude and phase of the fundamental."""
    T = 2.0
    res = run_trap(period_s=T, eps0_per_s=EPS0, cycles=3, controller="none", centroid_noise_um=0.0, brownian=False)
    cfg, reg = res.config, stokestrap.PressureRegulator()
    w = 2 * np.pi / T
    last = res.t_fine_s >= 2 * T - 1e-9
    A, lag = fundamental(res.t_fine_s[last], res.eps_x_per_s[last], w)
    s = 1j * w
    b = reg.slow_fraction
    G = np.exp(-s * reg.dead_time_s) * ((1 - b) / (reg.tau_fast_s * s + 1) ** 2 + b / (reg.tau_slow_s * s + 1))
    h = w * cfg.control_period_s / 2
    H = G * np.exp(-s * cfg.latency_s) * np.exp(-1j * h) * np.sin(h) / h
    assert A / EPS0 == pytest.approx(abs(H), abs=2e-3)
    assert lag == pytest.approx(-np.angle(H), abs=2e-3)


@pytest.mark.parametrize("period_s,cycles", [(2.0, 2), (15.0, 1)])
def test_mpc_traps_under_laoe_at_the_largest_strain_rate(period_s, cycles):
    """Bounds: the floor set by centroid noise (0.02 um, Kalman-filtered to ~0.012 um per axis)
    and Brownian motion during the ~1-step loop delay (~0.009 um per axis) is ~0.02 um radial;
    0.05 um allows for the slow regulator mode and is half the done-when 0.1 um. Strain: with
    preview and the regulator model the period-mean error is limited only by the QP weights
    (< 1 %); the instantaneous error adds the 30 ms hold ripple (< 2 %)."""
    m = run_trap(period_s=period_s, eps0_per_s=EPS0, cycles=cycles, radius_um=10.0, controller="mpc",
                 regulators="lagged", centroid_noise_um=0.02, seed=0).metrics
    assert m["trapped"] and m["escape_events"] == 0 and m["solver_failures"] == 0
    assert m["rms_position_error_um"] < 0.05
    assert m["max_position_error_um"] < 0.15
    assert m["strain_rate_rel_rms_error"] < 0.01
    assert m["strain_rate_rel_rms_error_instant"] < 0.02
    assert m["strain_amplitude_ratio"] == pytest.approx(1.0, abs=0.01)
    assert abs(m["strain_phase_lag_rad"]) < 0.01
    for key in ("rms_position_error_um", "max_position_error_um", "strain_rate_rel_rms_error",
                "mpc_solve_ms_median", "mpc_solve_ms_max"):
        assert np.isfinite(m[key])
    # a = 10 um: bending time mu a^3 / kappa ~ 330 s, so Ca = 2.5 * 330 and De = 330 / T
    assert m["Ca"] == pytest.approx(2.5 * stokestrap.constants.bending_time_s(10e-6))
    assert m["De"] * period_s == pytest.approx(stokestrap.constants.bending_time_s(10e-6))


def test_mpc_beats_the_pi_baseline():
    kw = dict(period_s=2.0, eps0_per_s=EPS0, cycles=2, centroid_noise_um=0.02, seed=0)
    pi = run_trap(controller="pi", **kw).metrics
    mpc = run_trap(controller="mpc", **kw).metrics     # same random numbers
    assert pi["trapped"]
    assert mpc["rms_position_error_um"] < pi["rms_position_error_um"]
    assert mpc["strain_rate_rel_rms_error"] < 0.1 * pi["strain_rate_rel_rms_error"]
    assert abs(mpc["strain_phase_lag_rad"]) < 0.1 * abs(pi["strain_phase_lag_rad"])


def test_pluggable_measurement_with_missed_frames():
    calls = {"n": 0}
    base = NoisyCentroid(0.02)

    def flaky(t_s, vesicle, rng):
        calls["n"] += 1
        return None if calls["n"] % 4 == 0 else base(t_s, vesicle, rng)

    res = run_trap(period_s=2.0, eps0_per_s=EPS0, cycles=1, controller="mpc", measure=flaky, seed=2)
    assert calls["n"] == res.t_s.size
    assert np.isnan(res.measured_um).any()
    assert res.metrics["trapped"] and res.metrics["rms_position_error_um"] < 0.06


@pytest.mark.parametrize("kwargs,name", [
    (dict(control_period_s=0.5), "control_period_s"),
    (dict(period_s=0.2), "control_period_s"),
    (dict(p_min_pa=3000.0, p_max_pa=2000.0), "p_max_pa"),
    (dict(p_min_pa=-10.0), "p_min_pa"),
    (dict(viscosity_pa_s=-0.03), "viscosity_pa_s"),
    (dict(eps0_per_s=5.0), "eps0_per_s"),
    (dict(controller="lqr"), "controller"),
    (dict(regulators="slow"), "regulators"),
    (dict(radius_um=-1.0), "radius_um"),
    (dict(dt_sim_s=0.0007), "dt_sim_s"),
    (dict(centroid_noise_um=-0.1), "centroid_noise_um"),
])
def test_bad_input_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        TrapConfig(**kwargs)


def test_on_step_reports_every_control_step():
    steps = []
    res = run_trap(period_s=2.0, eps0_per_s=1.0, cycles=0.25, controller="pi", on_step=steps.append)
    assert len(steps) == res.t_s.size
    assert all(isinstance(s, TrapStep) for s in steps)
    assert np.allclose(steps[-1].command_pa, res.command_pa[-1])


def test_typed_step_record_fields_match_the_series():
    """Every TrapStep field is the control-step series of TrapResult, or the fine-step series
    at the period's last fine step; missed frames are NaN in measured_um."""
    from dataclasses import fields
    calls = {"n": 0}

    def every_third_missed(t_s, vesicle, rng):
        calls["n"] += 1
        return None if calls["n"] % 3 == 0 else NoisyCentroid(0.02)(t_s, vesicle, rng)

    steps = []
    res = run_trap(period_s=2.0, eps0_per_s=1.0, cycles=0.25, controller="mpc", measure=every_third_missed,
                   on_step=steps.append)
    assert {f.name for f in fields(TrapStep)} == set(STEP_SERIES) | {"pressure_pa", "eps_x_per_s", "eps_ref_per_s"}
    for name in STEP_SERIES:
        assert np.array_equal(np.array([getattr(s, name) for s in steps]), getattr(res, name), equal_nan=True), name
    assert np.isnan(steps[2].measured_um).all() and np.isfinite(steps[1].measured_um).all()
    sub = int(round(res.config.control_period_s / res.config.dt_sim_s))
    last_fine = np.arange(1, len(steps) + 1) * sub - 1
    assert np.array_equal([s.pressure_pa for s in steps], res.pressure_pa[last_fine])
    assert np.array_equal([s.eps_x_per_s for s in steps], res.eps_x_per_s[last_fine])
    assert np.array_equal([s.eps_ref_per_s for s in steps], res.eps_ref_per_s[last_fine])


def test_mpc_is_offset_free_under_a_slow_drift():
    """A constant background velocity (slow drift) is learnt by the estimator's drift state:
    the trap error is that of the drift-free run, while PI's integral action lags behind."""
    kw = dict(period_s=2.0, eps0_per_s=EPS0, cycles=2, seed=1)
    still = run_trap(controller="mpc", **kw).metrics
    drift = run_trap(controller="mpc", drift_um_per_s=(0.5, -0.3), **kw).metrics
    pi = run_trap(controller="pi", drift_um_per_s=(0.5, -0.3), **kw).metrics
    assert drift["trapped"] and pi["trapped"]
    assert drift["rms_position_error_um"] < 1.1 * still["rms_position_error_um"]
    assert drift["rms_position_error_um"] < pi["rms_position_error_um"]


@pytest.mark.slow
@pytest.mark.parametrize("period_s", [2.0, 15.0])
@pytest.mark.parametrize("radius_um", [5.0, 25.0])
def test_mpc_traps_over_the_paper_range_and_beats_pi_on_average(period_s, radius_um):
    """Paper range a = 5-25 um, T = 2-15 s, two cycles, three seeds each. Position error is at
    the floor set by the Kalman estimate of the noisy centroid (both controllers sit ~20 % above
    it), so for large, slowly diffusing vesicles MPC and PI tie within the seed scatter (5 %)."""
    mpc_rms, pi_rms = [], []
    for seed in range(3):
        kw = dict(period_s=period_s, eps0_per_s=EPS0, cycles=2, radius_um=radius_um, seed=seed)
        m = run_trap(controller="mpc", **kw).metrics
        p = run_trap(controller="pi", **kw).metrics
        assert m["trapped"] and m["solver_failures"] == 0
        assert m["rms_position_error_um"] < 0.06 and m["strain_rate_rel_rms_error"] < 0.01
        mpc_rms.append(m["rms_position_error_um"])
        pi_rms.append(p["rms_position_error_um"])
    assert np.mean(mpc_rms) < 1.05 * np.mean(pi_rms)


def test_batched_control_period_equals_the_per_step_loop():
    """The plant's hold() and the vesicle's advance_many() reproduce the fine-step loop exactly."""
    from stokestrap.vesicle_point import PointVesicle

    class PerStep:   # a vesicle model without advance_many forces the per-step path
        def __init__(self):
            self.v = PointVesicle(radius_um=10.0)

        @property
        def position_m(self):
            return self.v.position_m

        def advance(self, *args):
            self.v.advance(*args)

    kw = dict(period_s=2.0, eps0_per_s=2.5, cycles=0.5, controller="pi", seed=3, pressure_noise_pa=5.0)
    fast = run_trap(**kw)
    slow = run_trap(vesicle=PerStep(), **kw)
    np.testing.assert_allclose(fast.position_fine_um, slow.position_fine_um, rtol=0, atol=1e-9)
    np.testing.assert_allclose(fast.pressure_pa, slow.pressure_pa, rtol=1e-12)
    np.testing.assert_allclose(fast.eps_x_per_s, slow.eps_x_per_s, rtol=1e-12, atol=1e-12)
