"""MPC: prediction model against the plant, QP routes agree, constraints hold, bad input."""
from __future__ import annotations

import numpy as np
import pytest

from stokestrap.control.base import LAOEReference, Observation
from stokestrap.control.model import KPA, TrapModel
from stokestrap.control.mpc import MPCConfig, MPCController
from stokestrap.control.pi import PressureLimits
from stokestrap.device.crossslot import CrossSlot, FlowState
from stokestrap.device.regulator import PressureRegulator
from stokestrap.trap import TrapConfig, run_trap
from stokestrap.vesicle_point import PointVesicle

LIM = PressureLimits(138.0, 2758.0, 1448.0, 13790.0)


def _model(reg=None):
    return TrapModel(CrossSlot(), reg or PressureRegulator(), 0.030, 0.020)


def test_prediction_model_matches_the_fine_plant():
    """Step means of strain rate are exact; positions agree to the frozen-strain approximation."""
    cs, reg = CrossSlot(), PressureRegulator()
    model = _model(reg)
    rng = np.random.default_rng(4)
    dt, sub = 0.0005, 60
    plant = reg.discrete(dt, 0.020)
    xi = np.tile(plant.steady_state(np.array([LIM.base_pa]))[:, None], (1, 4))
    s = model.rest_state(np.full(4, LIM.base_pa), (0.3, -0.2))
    v = PointVesicle(brownian=False, position_m=np.array([0.3e-6, -0.2e-6]))
    worst_eps, worst_pos = 0.0, 0.0
    for k in range(40):
        u = LIM.base_pa + np.array([1, 1, -1, -1]) * 900 * np.sin(0.3 * k) + 10 * rng.standard_normal(4)
        eps_fine = []
        for _ in range(sub):
            pbar = (plant.Cavg @ xi)[0]
            xi = plant.Ad @ xi + plant.Bd @ u[None, :]
            flow = FlowState(float(cs.strain_gain @ pbar), cs.translation_gain @ pbar)
            eps_fine.append(flow.eps_x_per_s)
            v.advance(0.0, dt, flow, rng)
        eps_model = model.mean_strain(s, u / KPA)
        worst_eps = max(worst_eps, abs(eps_model - np.mean(eps_fine)))
        A, B = model.matrices(eps_model)
        s = A @ s + B @ (u / KPA)
        worst_pos = max(worst_pos, np.max(np.abs(s[:2] - v.position_m * 1e6)))
    assert worst_eps < 1e-9
    assert worst_pos < 0.01 * 0.3     # < 1 % of the offsets after 1.2 s of strain up to 2.6 1/s


def _obs(model, t=0.37):
    s = model.rest_state(np.full(4, LIM.base_pa) + [200.0, 200.0, -200.0, -200.0], (0.4, -0.25))
    s[2:4] = [0.1, -0.05]
    return Observation(t, None, s, s[:2])


@pytest.mark.parametrize("solver,formulation", [("osqp", "condensed"), ("qrqp", "condensed"),
                                                ("proxqp", "condensed"), ("qrqp", "sparse"), ("osqp", "sparse")])
def test_qp_routes_agree(solver, formulation):
    model = _model()
    ref = LAOEReference(2.5, 2.0)
    base = MPCController(model, ref, LIM, MPCConfig(solver="qpoases", formulation="condensed"))
    other = MPCController(model, ref, LIM, MPCConfig(solver=solver, formulation=formulation))
    obs = _obs(model)
    u0 = base.command(obs.t_s, obs)
    u1 = other.command(obs.t_s, obs)
    assert other.failures == 0
    assert np.max(np.abs(u1 - u0)) < 1e-3 * np.max(np.abs(u0 - LIM.base_pa))


def test_constraints_hold_while_recovering_a_large_offset():
    """A 2 um offset asks for far more than the slew limit: the commands stay inside the
    pressure window and the rate limit, and the vesicle is brought back."""
    res = run_trap(period_s=2.0, eps0_per_s=2.5, cycles=1, controller="mpc", initial_position_um=(2.0, -1.5),
                   rate_limit_pa_per_s=3000.0, settle_s=0.0, seed=1)
    cfg = res.config
    u = res.command_pa
    assert u.min() >= cfg.p_min_pa - 1e-6 and u.max() <= cfg.p_max_pa + 1e-6
    du = np.abs(np.diff(np.vstack([np.full(4, cfg.base_pa), u]), axis=0))
    assert du.max() <= cfg.rate_limit_pa_per_s * cfg.control_period_s * (1 + 1e-6)
    assert du.max() >= 0.99 * cfg.rate_limit_pa_per_s * cfg.control_period_s       # the limit was active
    assert res.metrics["trapped"]
    assert np.hypot(*res.position_um[-10:].T).max() < 0.1


def test_warm_started_solver_is_reused():
    model = _model(PressureRegulator.ideal())
    mpc = MPCController(model, LAOEReference(1.0, 2.0), LIM, MPCConfig(horizon=5))
    obs = _obs(model)
    for k in range(5):
        mpc.command(0.03 * k, obs)
    assert len(mpc.solve_ms) == 5 and mpc.failures == 0


@pytest.mark.parametrize("kwargs,name", [
    (dict(horizon=1), "horizon"),
    (dict(horizon=10.5), "horizon"),
    (dict(w_pos=0.0), "w_pos"),
    (dict(w_eps=-1.0), "w_eps"),
    (dict(solver="gurobi"), "solver"),
    (dict(formulation="dense"), "formulation"),
])
def test_bad_mpc_config_names_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MPCConfig(**kwargs)


def test_impossible_pressure_bounds():
    with pytest.raises(ValueError, match="base_pa"):
        PressureLimits(100.0, 200.0, 300.0, 1000.0)
    with pytest.raises(ValueError, match="rate_limit_pa_per_s"):
        TrapConfig(rate_limit_pa_per_s=0.0)


def test_failed_solve_falls_back_to_the_previous_plan():
    model = _model()
    mpc = MPCController(model, LAOEReference(2.5, 2.0), LIM, MPCConfig(horizon=5))
    obs = _obs(model)
    u_ok = mpc.command(obs.t_s, obs)
    plan_next = mpc._w_warm[:4].copy()
    bad = Observation(obs.t_s + 0.03, None, np.full_like(obs.state, np.nan), obs.position_um)
    u_fb = mpc.command(bad.t_s, bad)
    assert mpc.failures == 1
    assert np.all(np.isfinite(u_fb))
    assert np.all((u_fb >= LIM.p_min_pa - 1e-9) & (u_fb <= LIM.p_max_pa + 1e-9))
    # the planned next input, limited by the slew rate from the last command
    r = LIM.rate_limit_pa_per_s * model.Ts_s
    assert np.allclose(u_fb, np.clip(plan_next * KPA, u_ok - r, u_ok + r))
    # and the controller recovers on good data
    mpc.command(obs.t_s + 0.06, obs)
    assert mpc.failures == 1
