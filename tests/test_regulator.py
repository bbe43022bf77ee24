"""Pressure regulator model: fitted step response, discretisation, bad input."""
from __future__ import annotations

import numpy as np
import pytest

from stokestrap import PressureRegulator
from stokestrap.device.lti import discretize
from stokestrap.device.regulator import step_metrics


def test_default_step_rise_and_settling_from_simulation():
    reg = PressureRegulator()
    dt = 1e-4
    t = np.arange(0.0, 1.0, dt)
    y = reg.simulate(np.ones_like(t), dt)           # discrete-time simulation, not the formula
    rise, settle = step_metrics(t, y)
    assert abs(rise - 0.020) < 0.1 * 0.020
    assert abs(settle - 0.300) < 0.1 * 0.300
    # the fit is exact, so the simulated step is within interpolation error of the targets
    assert rise == pytest.approx(0.020, rel=1e-3)
    assert settle == pytest.approx(0.300, rel=1e-3)
    # the simulation and the analytic step response agree
    assert np.max(np.abs(y - reg.step_response(t))) < 1e-10
    assert reg.step_response(np.array([-0.01, 0.0]))[0] == 0.0
    assert y[t < reg.dead_time_s - 1e-9].max() == 0.0          # nothing before the dead time


def test_one_lag_cannot_do_both_but_two_modes_can():
    """A first-order lag has rise tau ln 9 and settling tau ln 50 (analytic): 20 ms rise forces
    ~36 ms settling. step_metrics reproduces those analytic values."""
    tau = 0.020 / np.log(9.0)
    t = np.arange(0.0, 0.5, 1e-5)
    rise, settle = step_metrics(t, 1.0 - np.exp(-t / tau))
    assert rise == pytest.approx(tau * np.log(9.0), rel=1e-4)
    assert settle == pytest.approx(tau * np.log(50.0), rel=1e-4)
    assert settle < 0.05
    reg = PressureRegulator()
    assert reg.tau_fast_s < 0.02 < 0.1 < reg.tau_slow_s


@pytest.mark.parametrize("rise,settle,beta,theta", [(0.010, 0.200, 0.05, 0.002), (0.030, 0.500, 0.06, 0.0)])
def test_other_targets_are_fitted(rise, settle, beta, theta):
    reg = PressureRegulator(rise_s=rise, settle_s=settle, slow_fraction=beta, dead_time_s=theta)
    t = np.arange(0.0, 2 * settle, 2e-5)
    r, s = step_metrics(t, reg.step_response(t))
    assert r == pytest.approx(rise, rel=2e-3)
    assert s == pytest.approx(settle, rel=2e-3)


@pytest.mark.parametrize("delay", [0.0, 0.007, 0.023, 0.045])
def test_discrete_model_step_means_match_the_continuous_response(delay):
    """The ZOH model with a fractional and whole-step input delay reproduces the mean of the
    continuous step response over each control step (checked by fine quadrature)."""
    reg = PressureRegulator()
    Ts = 0.030
    sys = reg.discrete(Ts, extra_delay_s=delay)
    xi = np.zeros(sys.n_states)
    means = []
    for _ in range(20):
        means.append((sys.Cavg @ xi + sys.Davg[:, 0] * 1.0)[0])
        xi = sys.Ad @ xi + sys.Bd[:, 0] * 1.0
    fine = np.linspace(0, Ts, 3001)
    shifted = PressureRegulator()
    for k, mk in enumerate(means):
        tt = k * Ts + fine - delay
        ref = np.trapezoid(shifted.step_response(tt), fine) / Ts if hasattr(np, "trapezoid") else np.trapz(shifted.step_response(tt), fine) / Ts
        assert mk == pytest.approx(ref, abs=2e-4)


def test_ideal_regulator_and_pure_delay():
    reg = PressureRegulator.ideal()
    assert np.array_equal(reg.step_response(np.array([-1e-3, 0.0, 0.1])), [0.0, 1.0, 1.0])
    sys = discretize(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)), 0.03, 0.01)
    # input switched at step 0 is seen for 2/3 of step 0's mean, fully from step 1
    xi = np.zeros(sys.n_states)
    m0 = (sys.Cavg @ xi + sys.Davg[:, 0])[0]
    xi = sys.Ad @ xi + sys.Bd[:, 0]
    m1 = (sys.Cavg @ xi + sys.Davg[:, 0])[0]
    assert m0 == pytest.approx(2 / 3) and m1 == pytest.approx(1.0)


@pytest.mark.parametrize("kwargs,name", [
    (dict(slow_fraction=0.01), "slow_fraction"),
    (dict(dead_time_s=0.015), "dead_time_s"),
    (dict(settle_s=0.04), "settle_s"),
    (dict(rise_s=-0.01), "rise_s"),
    (dict(kind="pneumatic"), "kind"),
])
def test_bad_regulator_input_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PressureRegulator(**kwargs)
