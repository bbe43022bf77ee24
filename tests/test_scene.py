"""Scene files: validation names the key and the allowed range; SI <-> Ca, De conversion."""
import pytest

import stokestrap
from stokestrap.config import ConfigError
from stokestrap.constants import bending_time_s


def test_defaults_and_conversion():
    s = stokestrap.Scene()
    # a = 10 um, mu = 0.030 Pa s, kappa = 22.3 kT at 22 C: mu a^3 / kappa ~ 330 s (PHYSICS.md)
    assert s.bending_time_s == pytest.approx(330, rel=0.01)
    assert s.Ca == pytest.approx(1.0 * s.bending_time_s)
    assert s.De == pytest.approx(s.bending_time_s / 2.0)
    nd = stokestrap.Scene.from_dict({"vesicle": {"radius_um": 5.0}, "protocol": {"Ca": 20.0, "De": 10.0}})
    assert nd.eps0_per_s == pytest.approx(20.0 / bending_time_s(5e-6))
    assert nd.period_s == pytest.approx(bending_time_s(5e-6) / 10.0)
    assert nd.duration_s == pytest.approx(10.0 + 2 * nd.period_s)


def test_needs_only_what_is_named():
    s = stokestrap.Scene.from_dict({"vesicle": {"model": "tracer"}, "device": {"regulators": "ideal"},
                                    "protocol": {"eps0_per_s": 1.0, "period_s": 2.0}})
    n = s.needs()
    assert not n["shape_solver"] and not n["rendering"] and not n["regulator_dynamics"]
    b = stokestrap.Scene.from_dict({"vesicle": {"model": "bi"}, "imaging": {"mode": "rendered"},
                                    "protocol": {"eps0_per_s": 1.0, "period_s": 2.0}})
    assert b.needs()["shape_solver"] and b.needs()["rendering"]


def test_toml_round_trip(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('name = "demo"\n[vesicle]\nmodel = "quasi-spherical"\nnu = 0.85\n'
                 '[protocol]\neps0_per_s = 2.0\nperiod_s = 4.0\ncycles = 3\n')
    s = stokestrap.Scene.from_toml(p)
    assert s.name == "demo" and s.vesicle.nu == 0.85 and s.protocol.cycles == 3.0
    assert stokestrap.Scene.from_dict(s.to_dict()) == s


@pytest.mark.parametrize("data, words", [
    ({"vesicle": {"colour": "red"}}, ["unknown key vesicle.colour", "radius_um"]),
    ({"vesicle": {"nu": 1.3}}, ["vesicle.nu", "out of range", "<= 1.0"]),
    ({"vesicle": {"radius_um": -2}}, ["vesicle.radius_um", "um"]),
    ({"vesicle": {"model": "capsule"}}, ["vesicle.model", "'bi'"]),
    ({"protocol": {"cycles": 2}}, ["protocol", "missing value"]),
    ({"protocol": {"eps0_per_s": 1, "period_s": 2, "Ca": 3}}, ["not both"]),
    ({"fluid": {"viscosity_pa_s": -0.03}}, ["fluid.viscosity_pa_s", "Pa s"]),
    ({"controller": {"period_s": 0.3}}, ["controller.period_s", "period/10"]),
    ({"vesicle": {"level": 2.5}}, ["vesicle.level", "integer"]),
    ({"detector": {}}, ["unknown section [detector]"]),
    ({"imaging": {"mode": "rendered", "camera": {"pixel_size_um": -0.1}}}, ["imaging.camera.pixel_size_um", "> 0"]),
    ({"imaging": {"camera": {"pixel_size": 0.1}}}, ["unknown key imaging.camera.pixel_size", "pixel_size_um"]),
    ({"imaging": {"camera": {"shape": [256]}}}, ["imaging.camera.shape", "wrong type"]),
    ({"controller": {"settings": {"horizon": 1}}}, ["controller.settings.horizon", "[2, 200]"]),
    ({"controller": {"type": "pi", "settings": {"horizon": 10}}}, ["unknown key controller.settings.horizon",
                                                                  "k_p_per_s"]),
    ({"controller": {"type": "none", "settings": {"horizon": 10}}}, ["controller.settings", "takes no settings"]),
    ({"device": {"crossslot": {"width_m": 2.0}}}, ["device.crossslot.width_m", "(0.0, 0.1)"]),
    ({"vesicle": {"solver": "strong-flow"}}, ["vesicle", "solver", "model = \"bi\"", "'tracer'"]),
    ({"vesicle": {"model": "bi", "solver": "fast"}}, ["vesicle.solver", "'strong-flow'"]),
])
def test_bad_scenes_fail_with_clear_messages(data, words):
    data.setdefault("protocol", {"eps0_per_s": 1.0, "period_s": 2.0})
    with pytest.raises(ConfigError) as err:
        stokestrap.Scene.from_dict(data)
    for w in words:
        assert w in str(err.value)


def test_bad_toml_file(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text("[vesicle\nnu = 0.9")
    with pytest.raises(ConfigError, match="not valid TOML"):
        stokestrap.Scene.from_toml(p)
    with pytest.raises(ConfigError, match="not found"):
        stokestrap.Scene.from_toml(tmp_path / "missing.toml")


def test_every_shipped_scene_validates():
    """The example scenes in data/scenes/ parse and validate, and the full-twin scene calls
    for every component (shape solver, rendering, lagged regulators, MPC)."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[1] / "data" / "scenes"
    scenes = {p.stem: stokestrap.Scene.from_toml(p) for p in sorted(root.glob("*.toml"))}
    assert len(scenes) >= 4
    full = scenes["bi_imaging_mpc"]
    needs = full.needs()
    assert needs["shape_solver"] and full.imaging.mode == "rendered" and full.controller.type == "mpc"
    assert full.vesicle.level == 3 and full.protocol.cycles >= 2 and full.protocol.equilibration_s >= 10


def test_sub_tables_are_typed_and_reach_their_components():
    """camera, controller settings and cross-slot tables become dataclasses at load; the camera and
    cross-slot tables hold exactly their component's fields, and the run builds from them."""
    from dataclasses import fields
    from stokestrap.camera import Camera
    from stokestrap.control.mpc import MPCConfig
    from stokestrap.control.pi import PIConfig
    from stokestrap.experiment import build_camera, build_crossslot, build_trap_config
    from stokestrap.scene import CameraSettings, CrossSlotSettings
    assert [f.name for f in fields(CameraSettings)] == [f.name for f in fields(Camera)]
    assert {f.name for f in fields(CrossSlotSettings)} == {f.name for f in fields(stokestrap.CrossSlot) if f.init} - {
        "viscosity_pa_s"}
    s = stokestrap.Scene.from_dict({
        "protocol": {"eps0_per_s": 1.0, "period_s": 2.0},
        "controller": {"type": "pi", "settings": {"k_p_per_s": 3.0}},
        "imaging": {"mode": "rendered", "camera": {"shape": [128, 96], "psf": "airy"}},
        "device": {"crossslot": {"depth_m": 50e-6}}})
    assert s.controller.settings == PIConfig(k_p_per_s=3.0)
    assert build_trap_config(s).pi == PIConfig(k_p_per_s=3.0)
    assert s.imaging.camera.given() == {"shape": (128, 96), "psf": "airy"}
    cam = build_camera(s)
    assert cam.shape == (128, 96) and cam.psf == "airy" and cam.bleach_time_s > 1e9   # photobleaching off
    cs = build_crossslot(s)
    assert cs.depth_m == 50e-6 and cs.viscosity_pa_s == s.fluid.viscosity_pa_s
    assert stokestrap.Scene.from_dict(s.to_dict()) == s
    default = stokestrap.Scene()
    assert default.controller.settings == MPCConfig() and build_trap_config(default).mpc == MPCConfig()
    assert stokestrap.Scene.from_dict({"protocol": {"eps0_per_s": 1.0, "period_s": 2.0},
                                       "controller": {"type": "none"}}).controller.settings is None


def test_the_run_uses_the_scenes_crossslot():
    """A cross-slot calibrated to 1/30 of the default strain rate cannot reach the scene's eps0."""
    weak = stokestrap.Scene.from_dict({"protocol": {"eps0_per_s": 1.0, "period_s": 2.0, "cycles": 0.25,
                                                    "equilibration_s": 0.0},
                                       "device": {"crossslot": {"calibration_strain_per_s": 1.0}}})
    with pytest.raises(ValueError, match="eps0_per_s.*this cross-slot"):
        stokestrap.run_experiment(weak)
