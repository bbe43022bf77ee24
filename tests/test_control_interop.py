"""python-control interop: the regulator, the trap's linear model and the PI loop as control
systems whose responses match our own simulations; the tuning study in parallel."""
import numpy as np
import pytest

import stokestrap
from stokestrap.constants import M_PER_UM
from stokestrap.control.base import LAOEReference, Observation, PressureLimits
from stokestrap.control.model import TrapModel
from stokestrap.control.pi import PIConfig, PIController
from stokestrap.device.crossslot import CrossSlot
from stokestrap.device.plant import DevicePlant
from stokestrap.device.regulator import PressureRegulator, step_metrics

ct = pytest.importorskip("control")


def test_regulator_step_response_in_python_control_matches_ours():
    reg = PressureRegulator()
    t = np.linspace(0.0, 0.6, 30001)
    T, y = ct.step_response(reg.to_control(), T=t)        # continuous, dead time as a Pade approximant
    ours = reg.step_response(t)
    assert np.abs(y - ours).max() < 2e-3                  # the Pade's first milliseconds
    assert np.abs(y - ours)[t > 0.01].max() < 1e-6
    rise, settle = step_metrics(T, y)
    assert rise == pytest.approx(0.020, rel=1e-3) and settle == pytest.approx(0.300, rel=1e-3)   # 20 ms / 300 ms
    assert ct.dcgain(reg.to_control()) == pytest.approx(1.0)
    sysd = reg.to_control(dt_s=0.002)                     # exact ZOH with the dead time as a buffer
    Td, yd = ct.step_response(sysd, T=np.arange(300) * 0.002)
    assert np.abs(yd - reg.step_response(Td)).max() < 1e-12
    # the magnitude of the Bode plot is the delay-free G(j w); the phase lags by w theta
    w = np.array([10.0, 100.0, 1000.0])
    A, B, C, D = reg.state_space()
    G0 = np.array([(C @ np.linalg.solve(1j * wi * np.eye(3) - A, B) + D)[0, 0] for wi in w])
    resp = ct.frequency_response(reg.to_control(), w)
    assert np.allclose(np.abs(resp.complex), np.abs(G0), rtol=1e-9)
    assert np.allclose(np.angle(resp.complex * np.exp(1j * w * reg.dead_time_s) / G0), 0, atol=1e-4)   # Pade phase
    ideal = PressureRegulator.ideal().to_control()
    assert ideal.nstates == 0 and ct.dcgain(ideal) == 1.0


def test_trap_model_in_python_control_matches_the_device_plant():
    """Per control period, the linear model's strain rate and position equal the device plant's
    fine-step simulation of the same commands (both exact zero-order holds)."""
    cs, reg = CrossSlot(), PressureRegulator()
    Ts, dt, latency, base = 0.030, 0.0005, 0.020, 1450.0
    model = TrapModel(cs, reg, Ts, latency)
    sys = model.to_control(eps_x_per_s=0.0)
    assert sys.dt == Ts and sys.ninputs == 4 and sys.noutputs == 3
    n = 40
    rng = np.random.default_rng(0)
    u = base + np.cumsum(rng.normal(0.0, 20.0, (n, 4)), axis=0)     # pressure commands (Pa)
    plant = DevicePlant(cs, reg, dt, latency, base)
    sub = int(round(Ts / dt))
    eps_mean, x_um = [], [np.zeros(2)]
    for k in range(n):
        _, eps, U = plant.hold(u[k], sub)
        eps_mean.append(eps.mean())
        x_um.append(x_um[-1] + U.sum(axis=0) * dt / M_PER_UM)
    x0 = model.rest_state(np.full(4, base))
    resp = ct.forced_response(sys, T=np.arange(n) * Ts, U=u.T, X0=x0)
    y = resp.outputs
    assert np.allclose(y[2], eps_mean, rtol=1e-9, atol=1e-12)
    assert np.allclose(y[:2].T, np.array(x_um[:n]), rtol=1e-9, atol=1e-9)
    assert np.abs(y[2]).max() > 0.1 and np.abs(y[:2]).max() > 0.1      # the commands moved something


def test_pi_controller_in_python_control_matches_its_command():
    cs, Ts = CrossSlot(), 0.030
    lim = PressureLimits(p_min_pa=140.0, p_max_pa=2750.0, base_pa=1450.0, rate_limit_pa_per_s=13800.0)
    ref = LAOEReference(1.0, 2.0)
    pi = PIController(cs, ref, lim, Ts, PIConfig(k_p_per_s=6.0, k_i_per_s2=6.0))
    sys = pi.to_control()
    n = 50
    t = np.arange(n) * Ts
    e = np.stack([0.1 * np.sin(2 * np.pi * t / 0.7), 0.05 * np.cos(2 * np.pi * t / 1.1)])   # um
    dp = []
    for k in range(n):
        obs = Observation(t[k], e[:, k], np.zeros(4), e[:, k])
        p = pi.command(t[k], obs)
        dp.append(p - cs.pressures_for(float(ref.eps_x(t[k])), (0.0, 0.0), lim.base_pa))
    y = ct.forced_response(sys, T=t, U=e).outputs
    assert np.allclose(y.T, np.array(dp), rtol=1e-9, atol=1e-9)
    assert np.abs(y).max() > 0.1
    assert np.allclose(sys.poles(), 1.0)      # integral action: a pole at z = 1 per axis


def test_tuning_study_runs_its_points_in_parallel():
    from stokestrap.tuning import TuneConfig, run_tuning
    cfg = TuneConfig(trap={"cycles": 0.5, "period_s": 2.0, "eps0_per_s": 1.0}, horizons=[5], w_eps=[], w_dU=[],
                     control_periods_s=[], latencies_s=[], regulators=[], pi_gains=[], pi_leads_s=[0.028])
    one = run_tuning(cfg, progress=False, workers=1)
    two = run_tuning(cfg, progress=False, workers=2)
    assert len(one) == 5 and list(two["study"]) == list(one["study"])       # plan order kept
    timing = [c for c in one.columns if c.startswith("solver_") and c != "solver_failures"]
    rest = [c for c in one.columns if c not in timing]
    assert one[rest].equals(two[rest])       # every point is seeded: the same table, timings apart
    with pytest.raises(ValueError, match="workers"):
        run_tuning(cfg, progress=False, workers=0)
