"""Typed scene tables (pydantic): every problem at once, no unknown key, typed settings, the
JSON Schema of ``stokestrap scene --schema`` and its one source of the nu and level ranges."""
import json
from pathlib import Path

import pytest

import bisolver
import stokestrap
from stokestrap.cli import main
from stokestrap.config import ConfigError

SCENES = sorted((Path(__file__).resolve().parents[1] / "data" / "scenes").glob("*.toml"))
PROTOCOL = {"eps0_per_s": 1.0, "period_s": 2.0}


def _problems(data: dict) -> ConfigError:
    with pytest.raises(ConfigError) as err:
        stokestrap.Scene.from_dict(data)
    return err.value


def test_three_bad_values_are_reported_together():
    err = _problems({"vesicle": {"nu": 1.3, "radius_um": -2.0}, "protocol": PROTOCOL,
                     "controller": {"period_s": 5.0}})
    msg = str(err)
    assert msg.startswith("3 errors:") and len(err.problems) == 3, msg
    assert "vesicle.nu = 1.3 is out of range: allowed 0.55 <= nu <= 1.0" in msg
    assert "vesicle.radius_um = -2.0 is out of range: allowed 1.0 <= radius_um <= 50.0 (um)" in msg
    assert "controller.period_s = 5.0 is out of range: allowed 0.001 <= period_s <= 1.0 (s)" in msg


def test_problems_of_sections_tables_and_components_are_reported_together(tmp_path):
    """Wrong types, unknown keys, a component's own check and a sub-table, in one file."""
    p = tmp_path / "bad.toml"
    p.write_text('[vesicle]\nlevel = 2.5\ncolour = "red"\n[protocol]\neps0_per_s = 1.0\nperiod_s = 2.0\n'
                 '[device.crossslot]\nwidth_m = 2.0\n[controller.settings]\nhorizon = 1\n'
                 '[imaging]\nmode = "rendered"\ncamera = { shape = [256], pixel_size_um = 0.1 }\n')
    with pytest.raises(ConfigError) as err:
        stokestrap.Scene.from_toml(p)
    lines = str(err.value).splitlines()
    assert lines[0] == "5 errors:", lines
    for words in ("vesicle.level = 2.5 has the wrong type: expected an integer",
                  "unknown key vesicle.colour: allowed keys in [vesicle] are model, radius_um, nu",
                  "device.crossslot.width_m: must be in (0.0, 0.1)",
                  "controller.settings.horizon: must be an integer in [2, 200]",
                  "imaging.camera.shape = [256] has the wrong type: expected 2 values (integer, integer)"):
        assert any(words in line for line in lines[1:]), (words, lines)


@pytest.mark.parametrize("data, key, valid", [
    ({"device": {"crossslott": {"width_m": 1e-3}}}, "device.crossslott", "pressure_noise_pa, crossslot"),
    ({"device": {"regulator": {"rise_s": 0.01}}}, "device.regulator", "regulators, pressure_noise_pa, crossslot"),
    ({"device": {"crossslot": {"viscosity_pa_s": 0.01}}}, "device.crossslot.viscosity_pa_s", "width_m"),
    ({"imaging": {"camera": {"pixel_size": 0.1}}}, "imaging.camera.pixel_size", "pixel_size_um"),
    ({"controller": {"settings": {"k_p_per_s": 1.0}}}, "controller.settings.k_p_per_s", "horizon, w_pos"),
])
def test_an_unknown_key_is_refused_naming_it_and_the_valid_ones(data, key, valid):
    """A key that does nothing is an error, at every level (a sub-table's keys too); the cross-slot
    viscosity is the fluid's, so [device.crossslot] has no key for it."""
    msg = str(_problems({**data, "protocol": PROTOCOL}))
    assert f"unknown key {key}: allowed keys in [{key.rsplit('.', 1)[0]}] are " in msg and valid in msg, msg


def test_device_crossslot_is_a_table_that_acts():
    """[device.crossslot] is not a key that does nothing: it reaches the run's CrossSlot."""
    from stokestrap.experiment import build_crossslot
    s = stokestrap.Scene.from_dict({"protocol": PROTOCOL, "device": {"crossslot": {"width_m": 250e-6}}})
    assert build_crossslot(s).width_m == 250e-6


@pytest.mark.parametrize("controller, key, value, expected", [
    ("mpc", "horizon", "ten", "an integer"),
    ("mpc", "horizon", 10.0, "an integer"),
    ("mpc", "w_pos", True, "a number"),
    ("mpc", "solver", 3, "a string"),
    ("mpc", "target_um", [0.0], "2 values (number, number)"),
    ("pi", "k_p_per_s", "6", "a number"),
])
def test_a_typed_controller_setting_of_the_wrong_type_names_its_key(controller, key, value, expected):
    msg = str(_problems({"protocol": PROTOCOL, "controller": {"type": controller, "settings": {key: value}}}))
    assert msg.startswith(f"controller.settings.{key} = ") and f"has the wrong type: expected {expected}" in msg, msg


def test_settings_tables_hold_exactly_their_components_fields():
    from dataclasses import fields

    from stokestrap.control.mpc import MPCConfig
    from stokestrap.control.pi import PIConfig
    from stokestrap.scene import MPCSettings, PISettings
    assert [f.name for f in fields(MPCSettings)] == [f.name for f in fields(MPCConfig)]
    assert [f.name for f in fields(PISettings)] == [f.name for f in fields(PIConfig)]
    s = stokestrap.Scene.from_dict({"protocol": PROTOCOL, "controller": {"settings": {"horizon": 20,
                                                                                      "target_um": [1.0, 2.0]}}})
    assert s.controller.settings == MPCConfig(horizon=20, target_um=(1.0, 2.0))


@pytest.mark.parametrize("path", SCENES, ids=lambda p: p.stem)
def test_every_shipped_scene_loads_and_matches_the_schema(path):
    import tomllib
    s = stokestrap.Scene.from_toml(path)
    assert s.name == path.stem
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.validate(tomllib.loads(path.read_text()), stokestrap.scene.scene_schema())


def test_the_schema_has_the_sections_and_bisolvers_ranges():
    schema = stokestrap.scene.scene_schema()
    assert {"vesicle", "fluid", "protocol", "device", "controller", "imaging", "effects", "output"} <= set(
        schema["properties"])
    vesicle = schema["$defs"]["VesicleConfig"]["properties"]
    assert (vesicle["nu"]["minimum"], vesicle["nu"]["maximum"]) == bisolver.NU_RANGE
    assert (vesicle["level"]["minimum"], vesicle["level"]["maximum"]) == bisolver.LEVEL_RANGE
    assert vesicle["radius_um"]["unit"] == "um" and vesicle["model"]["enum"] == ["tracer", "rigid",
                                                                                  "quasi-spherical", "bi", "droplet"]
    assert schema["$defs"]["VesicleConfig"]["additionalProperties"] is False
    jsonschema = pytest.importorskip("jsonschema")
    jsonschema.Draft202012Validator.check_schema(schema)
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate({"vesicle": {"nu": 1.3}}, schema)


def test_scene_schema_command(capsys):
    assert main(["scene", "--schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert schema == stokestrap.scene.scene_schema()
    assert {"vesicle", "fluid", "protocol", "device", "controller", "imaging", "effects", "output"} <= set(
        schema["properties"])
    nu = schema["$defs"]["VesicleConfig"]["properties"]["nu"]
    assert (nu["minimum"], nu["maximum"]) == bisolver.NU_RANGE


def test_scene_command_checks_a_file(tmp_path, capsys):
    good = SCENES[0]
    assert main(["scene", str(good)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["scene"]["name"] == good.stem and out["derived"]["duration_s"] > 0
    bad = tmp_path / "bad.toml"
    keys = ["vesicle.nu", "vesicle.radius_um", "vesicle.lam", "vesicle.tol", "fluid.kappa_kt", "controller.period_s"]
    bad.write_text("[vesicle]\nnu = 1.3\nradius_um = -2.0\nlam = 1e9\ntol = 1.0\n[fluid]\nkappa_kt = 0.0\n"
                   "[controller]\nperiod_s = 5.0\n")
    assert main(["scene", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "6 errors:" in err and all(f"  {k} = " in err for k in keys), err   # every line, none cut short
    assert main(["scene"]) == 2 and "--schema" in capsys.readouterr().err
    assert main(["scene", str(good), "--schema"]) == 2


def test_nu_and_level_ranges_come_from_bisolver():
    lo, hi = bisolver.NU_RANGE
    lv_lo, lv_hi = bisolver.LEVEL_RANGE
    for nu in (lo, hi):
        stokestrap.Scene.from_dict({"vesicle": {"nu": nu}, "protocol": PROTOCOL})
    for level in (lv_lo, lv_hi):
        stokestrap.Scene.from_dict({"vesicle": {"level": level}, "protocol": PROTOCOL})
    msg = str(_problems({"vesicle": {"nu": hi + 0.01, "level": lv_hi + 1}, "protocol": PROTOCOL}))
    assert f"allowed {lo} <= nu <= {hi}" in msg and f"allowed {lv_lo} <= level <= {lv_hi}" in msg, msg


def test_a_scene_built_in_python_reports_its_problems_alike():
    from stokestrap.scene import VesicleConfig
    with pytest.raises(ConfigError) as err:
        VesicleConfig(nu=2.0, shape="cube")
    assert [p.loc for p in err.value.problems] == [("nu",), ("shape",)]
    assert "nu = 2.0 is out of range" in str(err.value) and "'prolate', 'oblate', 'sphere'" in str(err.value)


def test_a_long_list_of_problems_is_cut_short():
    err = _problems({"vesicle": {f"k{i}": 0 for i in range(40)}, "protocol": PROTOCOL})
    assert len(err.problems) == 40
    lines = str(err).splitlines()
    assert lines[0] == "40 errors:" and lines[-1].strip() == "... and 20 more" and len(lines) == 22
