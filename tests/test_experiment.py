"""Closed-loop virtual experiments: composition, regulator lag, crash safety, imaging in the loop."""
import json
import subprocess
import sys

import numpy as np
import pytest

import stokestrap
from stokestrap.experiment import read_experiment

BASE = {"protocol": {"eps0_per_s": 1.0, "period_s": 2.0, "cycles": 1, "equilibration_s": 0.5}}


def scene(**sections):
    d = json.loads(json.dumps(BASE))
    for k, v in sections.items():
        d.setdefault(k, {}).update(v)
    return stokestrap.Scene.from_dict(d)


def test_tracer_scene_never_loads_the_bi_solver_or_the_renderer(tmp_path):
    """Composition, checked in a fresh interpreter through sys.modules and the effects record."""
    code = f"""
import sys, json, stokestrap
s = stokestrap.Scene.from_dict({{"vesicle": {{"model": "tracer"}}, "device": {{"regulators": "ideal"}},
    "protocol": {{"eps0_per_s": 1.0, "period_s": 2.0, "cycles": 0.5, "equilibration_s": 0.0}}}})
r = stokestrap.run_experiment(s)
heavy = sorted(m for m in sys.modules if m.startswith(("bisolver.dynamics.stepper", "bisolver.bie.layer_potentials",
        "bisolver.bie.kernels", "stokestrap.camera", "stokestrap.imaging", "numba")))
print(json.dumps({{"heavy": heavy, "effects": r.effects}}))
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    rec = json.loads(out.stdout.strip().splitlines()[-1])
    assert rec["heavy"] == []
    e = rec["effects"]
    assert not e["shape_solver"] and not e["rendering"] and not e["regulator_dynamics"]
    assert not e["bi_solver_loaded"] and not e["renderer_loaded"] and e["frames_rendered"] == 0


def _regulator_lag(omega):
    """|G(i w)| and phase lag -arg G(i w) + w theta of the fitted regulator model."""
    reg = stokestrap.PressureRegulator()
    A, B, C, D = reg.state_space()
    G = (C @ np.linalg.solve(1j * omega * np.eye(len(A)) - A, B) + D)[0, 0]
    return abs(G), -np.angle(G) + omega * reg.dead_time_s


def test_regulator_lag_effect_on_realised_strain_rate_matches_the_regulator_model():
    """T = 2 s, open-loop feedforward: lagged minus ideal = the regulator's frequency response."""
    kw = dict(vesicle={"model": "tracer"}, controller={"type": "none"}, effects={"brownian": False},
              protocol={"cycles": 3})     # three cycles: the slow mode's start-up transient averages out
    lag = stokestrap.run_experiment(scene(device={"regulators": "lagged"}, **kw)).metrics
    ideal = stokestrap.run_experiment(scene(device={"regulators": "ideal"}, **kw)).metrics
    gain, phase = _regulator_lag(2 * np.pi / 2.0)
    ratio = lag["strain_amplitude_ratio"] / ideal["strain_amplitude_ratio"]
    dphi = lag["strain_phase_lag_rad"] - ideal["strain_phase_lag_rad"]
    assert ratio == pytest.approx(gain, abs=2e-3)
    assert dphi == pytest.approx(phase, rel=0.1, abs=2e-3)
    assert 0.02 < phase < 0.15          # a few degrees at T = 2 s: small but not negligible


def test_mpc_compensates_the_regulator_lag():
    kw = dict(vesicle={"model": "tracer"}, device={"regulators": "lagged"}, effects={"brownian": True})
    mpc = stokestrap.run_experiment(scene(controller={"type": "mpc"}, **kw)).metrics
    _, phase = _regulator_lag(2 * np.pi / 2.0)
    assert mpc["trapped"]
    assert abs(mpc["strain_phase_lag_rad"]) < 0.3 * phase
    assert mpc["strain_rate_rel_rms_error"] < 0.02


def test_killed_run_leaves_a_readable_file(tmp_path):
    path = tmp_path / "killed.h5"
    code = f"""
import os, stokestrap
import stokestrap.experiment as ex
s = stokestrap.Scene.from_dict({{"vesicle": {{"model": "tracer"}},
    "protocol": {{"eps0_per_s": 1.0, "period_s": 2.0, "cycles": 2, "equilibration_s": 0.0}}}})
orig = ex.ExperimentWriter.append
def dying(self, row):
    orig(self, row)
    if self.n == 45:
        self.h.flush()
        os._exit(9)
ex.ExperimentWriter.append = dying
stokestrap.run_experiment(s, out={str(path)!r})
"""
    r = subprocess.run([sys.executable, "-c", code])
    assert r.returncode == 9
    rec = read_experiment(path)
    assert len(rec["t_s"]) >= 40
    assert np.all(np.isfinite(rec["position_um"][:40]))
    assert rec["command_pa"].shape[1] == 4
    assert "scene" in rec["attrs"]


def test_quasi_spherical_rendered_scene_measures_D_from_frames(tmp_path):
    """The full loop with imaging: centroid and D measured on rendered frames feed the MPC."""
    s = stokestrap.Scene.from_dict({
        "vesicle": {"model": "quasi-spherical", "radius_um": 5.0, "nu": 0.95},
        "protocol": {"Ca": 20.0, "De": 10.0, "cycles": 1, "equilibration_s": 0.3},
        "imaging": {"mode": "rendered", "camera": {"shape": [192, 192]}}})
    res = stokestrap.run_experiment(s, out=tmp_path / "qs.h5")
    m = res.metrics
    assert m["trapped"] and m["rms_position_error_um"] < 0.1
    assert m["frames_measured_fraction"] > 0.98
    assert m["D_rms_error"] < 0.01                # the bound for measured vs true D
    assert m["D_true_max"] > 0.1 and m["D_true_min"] < -0.1    # the vesicle really deformed
    assert res.effects["rendering"] and res.effects["frames_rendered"] > 50
    assert res.timings_s["render"] > 0 and res.timings_s["measure"] > 0
    rec = read_experiment(tmp_path / "qs.h5")
    assert np.isfinite(rec["D_measured"]).mean() > 0.98


def test_experiment_cli(tmp_path, capsys):
    from stokestrap.cli import main
    toml = tmp_path / "s.toml"
    toml.write_text('[vesicle]\nmodel = "rigid"\n[protocol]\neps0_per_s = 1.0\nperiod_s = 2.0\ncycles = 0.5\n'
                    'equilibration_s = 0.2\n[controller]\ntype = "pi"\n')
    assert main(["experiment", str(toml), "--out", str(tmp_path / "e.h5"), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "trapped" in out and (tmp_path / "e.png").exists()
    toml.write_text('[vesicle]\nnu = 3\n[protocol]\neps0_per_s = 1.0\nperiod_s = 2.0\n')
    assert main(["experiment", str(toml), "--out", str(tmp_path / "e.h5")]) == 2
    assert "vesicle.nu" in capsys.readouterr().err


def test_rendered_bi_scene_measures_the_true_D_and_stays_trapped(tmp_path):
    """Full BI shape under the realised gradient, imaged and measured in the loop (level 2)."""
    s = stokestrap.Scene.from_dict({
        "vesicle": {"model": "bi", "radius_um": 5.0, "nu": 0.9, "level": 2},
        "protocol": {"Ca": 20.0, "De": 5.0, "cycles": 0.3, "equilibration_s": 0.2},
        "imaging": {"mode": "rendered", "camera": {"shape": [192, 192]}}})
    res = stokestrap.run_experiment(s, out=tmp_path / "bi.h5")
    m = res.metrics
    assert m["trapped"] and m["rms_position_error_um"] < 0.1
    assert m["D_true_max"] - m["D_true_min"] > 0.1           # the shape really changed (compression phase)
    assert m["D_rms_error"] < 0.01 and m["frames_measured_fraction"] > 0.98
    # nu and a are taken during equilibration, as in the experiment (in flow the shape is not a
    # solid of revolution and the 2-D reconstruction is biased)
    assert m["nu_equilibration_rms_error"] < 0.01
    assert m["a_um_equilibration_rms_error"] < 0.01 * 5.0
    assert res.effects["shape_solver"] and res.effects["bi_solver_loaded"]
    assert res.timings_s["shape"] > 0


def test_experiment_rows_are_the_trap_steps_plus_the_sensed_shape(tmp_path):
    """ExperimentRow's fields are the record's series (widths as in the file), the trap fields of the
    series equal the TrapResult's, and a rendered scene counts only the frames it rendered."""
    from dataclasses import fields
    from stokestrap.experiment import SERIES, ExperimentRow
    from stokestrap.trap import STEP_SERIES
    assert [f.name for f in fields(ExperimentRow)] == list(SERIES)
    s = scene(vesicle={"model": "rigid", "radius_um": 5.0}, protocol={"cycles": 0.25, "equilibration_s": 0.1},
              imaging={"mode": "rendered", "frame_every": 2, "camera": {"shape": [128, 128]}})
    res = stokestrap.run_experiment(s, out=tmp_path / "r.h5")
    for name in STEP_SERIES:
        assert np.array_equal(res.series[name], getattr(res.trap, name), equal_nan=True), name
    rec = read_experiment(tmp_path / "r.h5")
    for name, width in SERIES.items():
        assert rec[name].shape == ((len(res.series["t_s"]),) if width == 1 else (len(res.series["t_s"]), width))
    n = len(res.series["t_s"])
    assert res.effects["frames_rendered"] == (n + 1) // 2
    assert np.isnan(res.series["D_measured"][1::2]).all() and np.isfinite(res.series["D_measured"][::2]).all()
    assert np.all(res.series["D_true"] == 0.0)     # a rigid sphere


def test_a_rendered_scene_sensor_needs_its_camera():
    from stokestrap.experiment import ComponentTimer, SceneSensor, build_camera
    s = scene(imaging={"mode": "rendered", "camera": {"shape": [64, 64]}})
    with pytest.raises(ValueError, match="camera"):
        SceneSensor(s, ComponentTimer())
    assert SceneSensor(s, ComponentTimer(), camera=build_camera(s)).camera.shape == (64, 64)
    assert build_camera(scene()) is None


def test_true_D_is_the_smooth_surface_D():
    """A shaped vesicle's true D is bisolver's smooth-surface D of its mesh: at level 3 it agrees
    with a level-6 mesh of the same quasi-spherical shape ten times better than the vertex box."""
    import bisolver
    from stokestrap.vesicle_models import QuasiSphericalModel
    from stokestrap.vesicle_point import PointVesicle
    m = QuasiSphericalModel(centre=PointVesicle(radius_um=5.0), tau_b_s=1.0, nu=0.95, level=3)
    m.model.advance(lambda t: 3.0 * np.diag([1.0, -1.0, 0.0]), 0.0, 0.3)
    v, f = m.unit_surface()
    assert m.true_D == bisolver.Vesicle(v, f).deformation()

    def box_D(vertices):
        lx, ly = np.ptp(vertices[:, 0]), np.ptp(vertices[:, 1])
        return (lx - ly) / (lx + ly)

    m.level = 6
    fine = box_D(m.unit_surface()[0])
    m.level = 3
    assert fine > 0.2                                  # the shape is really deformed
    assert abs(m.true_D - fine) < 0.2 * abs(box_D(v) - fine)


def test_a_strong_flow_bi_vesicle_remeshes_under_the_realised_gradient():
    """vesicle.solver = "strong-flow": the BI model runs bisolver's strong-flow recipe, so its mesh
    follows the shape. The shape it hands to the camera and the sensors stays one consistent
    mesh across remeshes: between solver steps it is extrapolated from the last two states, but
    not across a remesh, where the vertices are new (the extrapolation failed there, N changing)."""
    import bisolver
    from stokestrap.experiment.build import build_vesicle
    s = stokestrap.Scene.from_dict({"vesicle": {"model": "bi", "nu": 0.8, "level": 2, "solver": "strong-flow",
                                                "tol": 1e-3},
                                    "protocol": {"Ca": 100.0, "De": 10.0, "cycles": 0.25, "equilibration_s": 0.0}})
    ves = build_vesicle(s)
    assert ves.stepper.settings == bisolver.SolverSettings.strong_flow(tol=1e-3)
    eps = 100.0 / ves.tau_b_s                       # steady extension at Ca 100, in 1/s
    times = np.linspace(0.0, 0.03, 61) * ves.tau_b_s
    n0 = len(ves.unit_surface()[0])
    for t0, t1 in zip(times[:-1], times[1:]):
        ves.history.extend(np.array([t0]), np.array([eps]))
        ves.sync(t1)
        v, f = ves.unit_surface()
        assert f.max() == len(v) - 1 and np.all(np.isfinite(v))
    assert len(ves.stepper.remesh_events) >= 1 and len(v) != n0
    assert 0.3 < ves.true_D < 0.9
