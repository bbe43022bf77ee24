"""Hostile input to both command lines and to the main Python entry points (issue 20), with
generated bad values (hypothesis): every one must be refused with exit code 2 (CLI) or a
ValueError/TypeError (API), a short message naming the parameter, no traceback, the input
files untouched and no output left behind. Kept small (a few examples per property, no
deadline) so that the suite stays fast."""
from __future__ import annotations

import contextlib
import io
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import tifffile

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import bisolver  # noqa: E402
import stokestrap  # noqa: E402

# HOSTILE_EXAMPLES=300 python -m pytest tests/test_hostile_inputs.py: a deeper search (minutes)
FEW = settings(max_examples=int(os.environ.get("HOSTILE_EXAMPLES", 12)), deadline=None,
               derandomize="HOSTILE_EXAMPLES" not in os.environ,
               suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
MAX_MESSAGE = 1200      # characters: a message names the value, it does not print it

DEEP = [0]
for _ in range(1500):
    DEEP = [DEEP]
HUGE_TEXT = "9" * 20_000

# values no parameter accepts: wrong types, non-finite, out of every range, huge, deeply nested
NOT_A_NUMBER = st.one_of(st.none(), st.text(max_size=4), st.just(HUGE_TEXT), st.just(DEEP),
                         st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=2), st.integers(),
                                                                               max_size=2),
                         st.just(b"\xff\xfe"), st.just(1j))
NON_FINITE = st.sampled_from([math.nan, math.inf, -math.inf])
NEGATIVE = st.one_of(st.floats(max_value=-1e-9, allow_nan=False, allow_infinity=False),
                     st.integers(max_value=-1))
BAD_NUMBER = st.one_of(NOT_A_NUMBER, NON_FINITE, NEGATIVE, st.just(10 ** 40), st.just(1e300))
BAD_TEXT = st.one_of(st.text(min_size=1, max_size=6).filter(lambda s: s.strip()), st.just(HUGE_TEXT),
                     st.none(), st.integers(), st.just(DEEP))


def _api_refuses(call, name: str):
    """call() must raise ValueError or TypeError whose (short) message names ``name``."""
    with pytest.raises((ValueError, TypeError)) as exc:
        call()
    msg = str(exc.value)
    assert name in msg, f"{name!r} not in {msg[:300]!r}"
    assert len(msg) < MAX_MESSAGE, f"message of {len(msg)} characters"
    return msg


def _cli(main, argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:          # argparse: an option's own type failed (int("x"))
            code = exc.code
    return code, err.getvalue()


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """A good stack, a good scene, a good tuning file, a non-UTF-8 file, a deeply nested TOML."""
    d = tmp_path_factory.mktemp("hostile")
    v, f = bisolver.icosphere(3)
    cam = stokestrap.Camera(shape=(96, 96))
    frames = np.stack([stokestrap.render_frame(np.asarray(v) * 4.0, f, cam, rng=k) for k in range(2)])
    tifffile.imwrite(d / "stack.tif", frames, imagej=True, resolution=(1 / 0.16, 1 / 0.16),
                     metadata={"axes": "TYX", "unit": "um"})
    (d / "scene.toml").write_text('[vesicle]\nmodel = "tracer"\n[protocol]\neps0_per_s = 1.0\nperiod_s = 2.0\n'
                                  'cycles = 0.25\nequilibration_s = 0.0\n[controller]\ntype = "pi"\n')
    (d / "latin1.toml").write_bytes(b'name = "caf\xe9"\n[vesicle]\nmodel = "tracer"\n')
    (d / "deep.toml").write_text("[vesicle]\nnu = " + "[" * 3000 + "]" * 3000 + "\n")
    (d / "huge.toml").write_text("[vesicle]\nnu = \"" + "x" * 3_000_000 + "\"\n")
    (d / "bad.toml").write_text("[vesicle\nnu = 0.9\n")
    return d


# ---------------------------------------------------------------------------------- the API

@FEW
@given(bad=st.one_of(st.none(), st.integers(), st.floats(), st.just(DEEP), st.just(b"\x00")))
def test_read_stack_names_path(bad):
    _api_refuses(lambda: stokestrap.read_stack(bad), "path")


@FEW
@given(bad=st.one_of(NEGATIVE, NOT_A_NUMBER.filter(lambda v: v is not None), st.just(1.5), st.just(True),
                     st.integers(min_value=1, max_value=10 ** 6)))
def test_read_stack_names_channel(files, bad):
    _api_refuses(lambda: stokestrap.read_stack(files / "stack.tif", channel=bad), "channel")


@FEW
@given(bad=BAD_NUMBER.filter(lambda v: v is not None))      # (None: from the file)
def test_analyze_stack_names_pixel_size(files, bad):
    _api_refuses(lambda: stokestrap.analyze_stack(files / "stack.tif", pixel_size_um=bad), "pixel_size_um")


@FEW
@given(bad=st.one_of(BAD_NUMBER.filter(lambda v: v is not None), st.integers(min_value=41), st.integers(max_value=3),
                     st.just(12.5)))
def test_analyze_stack_names_n_modes(files, bad):
    _api_refuses(lambda: stokestrap.analyze_stack(files / "stack.tif", n_modes=bad), "n_modes")


FRAME = np.full((64, 64), 100, np.uint16)


@FEW
@given(bad=st.one_of(st.none(), st.text(max_size=3), st.just(DEEP), st.just(np.zeros((3, 3))),
                     st.just(np.zeros((0, 64))), st.just(np.zeros((2, 40, 40, 5))), st.just(np.full((40, 40), np.nan)),
                     st.just(np.array([["a"] * 40] * 40)), st.just(np.zeros((40, 40), complex)),
                     st.just(np.zeros((40, 40), object))))
def test_measure_and_detect_name_frame(bad):
    _api_refuses(lambda: stokestrap.measure(bad, pixel_size_um=0.16), "frame")
    _api_refuses(lambda: stokestrap.detect_vesicles(bad, pixel_size_um=0.24), "frame")


@FEW
@given(bad=BAD_NUMBER)
def test_measure_and_detect_name_pixel_size(bad):
    _api_refuses(lambda: stokestrap.measure(FRAME, pixel_size_um=bad), "pixel_size_um")
    _api_refuses(lambda: stokestrap.detect_vesicles(FRAME, pixel_size_um=bad), "pixel_size_um")


@FEW
@given(name=st.sampled_from(["min_radius_um", "max_radius_um"]), bad=BAD_NUMBER)
def test_detect_names_radii(name, bad):
    _api_refuses(lambda: stokestrap.detect_vesicles(FRAME, pixel_size_um=0.24, **{name: bad}), name)


SCENE_KEYS = [("vesicle", "nu"), ("vesicle", "radius_um"), ("vesicle", "level"), ("vesicle", "model"),
              ("fluid", "viscosity_pa_s"), ("protocol", "cycles"), ("protocol", "equilibration_s"),
              ("device", "pressure_noise_pa"), ("controller", "period_s"), ("controller", "type"),
              ("imaging", "frame_every"), ("effects", "centroid_noise_um"), ("output", "seed")]


@FEW
@given(key=st.sampled_from(SCENE_KEYS), data=st.data())
def test_scene_from_dict_names_the_key(key, data):
    section, name = key
    bad = data.draw(BAD_TEXT if name in ("model", "type") else st.one_of(BAD_NUMBER, st.text(max_size=3)))
    d = {"protocol": {"eps0_per_s": 1.0, "period_s": 2.0}}
    d.setdefault(section, {})[name] = bad
    _api_refuses(lambda: stokestrap.Scene.from_dict(d), f"{section}.{name}")


@FEW
@given(key=st.one_of(st.integers(), st.text(max_size=3), st.just("k" * 100_000)), section=st.booleans())
def test_scene_from_dict_unknown_keys_of_any_type(key, section):
    d = {key: {}} if section else {"vesicle": {key: 1}}
    if not section and key in ("model", "radius_um", "nu", "lam", "level", "shape", "tol", "x0_um", "y0_um"):
        return
    with pytest.raises(ValueError, match="unknown") as exc:
        stokestrap.Scene.from_dict(d)
    assert len(str(exc.value)) < MAX_MESSAGE


@pytest.mark.parametrize("name, match", [("latin1.toml", "not UTF-8"), ("deep.toml", "nested too deeply"),
                                         ("huge.toml", "vesicle.nu"), ("bad.toml", "not valid TOML"),
                                         ("missing.toml", "not found")])
def test_scene_from_toml_names_the_file(files, name, match):
    msg = _api_refuses(lambda: stokestrap.Scene.from_toml(files / name), match)
    assert name.split(".")[0] in msg or "vesicle.nu" in msg


TRAP_PARAMS = ["period_s", "eps0_per_s", "cycles", "radius_um", "centroid_noise_um", "seed", "control_period_s",
               "latency_s", "pressure_noise_pa", "settle_s", "p_min_pa", "escape_radius_um"]


@FEW
@given(name=st.sampled_from(TRAP_PARAMS), bad=BAD_NUMBER)
def test_run_trap_names_the_parameter(name, bad):
    if name in ("centroid_noise_um", "pressure_noise_pa", "settle_s", "latency_s", "p_min_pa") and bad == 0:
        return
    if name == "escape_radius_um" and isinstance(bad, float) and 0 < bad < math.inf:
        return        # any finite escape radius is one
    if name == "seed" and type(bad) is int and bad >= 0:
        return        # any integer >= 0 seeds numpy
    _api_refuses(lambda: stokestrap.run_trap(cycles=0.1, **{name: bad}), name)


@FEW
@given(name=st.sampled_from(["controller", "regulators"]), bad=BAD_TEXT)
def test_run_trap_names_the_choice(name, bad):
    if bad in ("mpc", "pi", "none", "lagged", "ideal"):
        return
    _api_refuses(lambda: stokestrap.run_trap(cycles=0.1, **{name: bad}), name)


@FEW
@given(bad=st.one_of(st.none(), st.text(max_size=3), st.just({"vesicle": {}}), st.integers()))
def test_run_experiment_names_scene(bad):
    _api_refuses(lambda: stokestrap.run_experiment(bad), "scene")


@FEW
@given(name=st.sampled_from(["nu", "level", "shape"]), bad=st.one_of(BAD_NUMBER, BAD_TEXT))
def test_make_vesicle_names_the_parameter(name, bad):
    valid = {"nu": lambda v: isinstance(v, (int, float)) and 0 < v <= 1,
             "level": lambda v: type(v) is int and 0 <= v <= 6, "shape": lambda v: v in ("prolate", "oblate", "sphere")}
    if valid[name](bad):
        return
    kw = {"nu": 0.9, "level": 1, "shape": "prolate", "relax": False}
    kw[name] = bad
    _api_refuses(lambda: bisolver.make_vesicle(**kw), name)


@pytest.fixture(scope="module")
def small_vesicle():
    return bisolver.make_vesicle(nu=0.9, level=1, relax=False)


@FEW
@given(name=st.sampled_from(["lam", "t_end", "dt", "tol"]), bad=BAD_NUMBER)
def test_simulate_names_the_parameter(small_vesicle, name, bad):
    if (name == "lam" and bad == 0) or (name in ("dt", "tol") and bad is None):   # valid values
        return
    if isinstance(bad, float) and 1e6 < bad < math.inf:
        return   # a huge but finite t_end, lam or dt is accepted: the run then stops (max_steps, SimulationError)
    kw = {"lam": 1.0, "t_end": 1e-3}
    kw[name] = bad
    _api_refuses(lambda: bisolver.simulate(small_vesicle, bisolver.LAOE(Ca=1.0, De=1.0), max_steps=2, **kw), name)


# ------------------------------------------------------------------------- the command lines

def _stokestrap_cases(d: Path) -> list[tuple[list[str], str]]:
    stack, scene, out = str(d / "stack.tif"), str(d / "scene.toml"), str(d / "out")
    return [
        (["analyze", stack, "--out", out + ".csv", "--pixel-size", "{num}"], "--pixel-size"),
        (["analyze", stack, "--out", out + ".csv", "--modes", "{int}"], "--modes"),
        (["analyze", stack, "--out", out + ".csv", "--channel", "{int}"], "--channel"),
        (["analyze", "{path}", "--out", out + ".csv"], "stack"),
        (["analyze", stack, "--out", "{path}"], "--out"),
        (["analyze", stack, "--out", out + ".csv", "--overlay", "{path}"], "--overlay"),
        (["experiment", "{path}", "--out", out + ".h5"], "scene"),
        (["experiment", scene, "--out", "{path}"], "--out"),
        (["experiment", scene, "--out", out + ".h5", "--plot", "{path}"], "--plot"),
        (["trap", "--cycles", "{num}"], "--cycles"),
        (["trap", "--period", "{num}"], "--period"),
        (["trap", "--seed", "{int}"], "--seed"),
        (["trap", "--noise", "{num}"], "--noise"),
        (["trap", "--horizon", "{int}"], "--horizon"),
        (["trap", "--controller", "{text}"], "--controller"),
        (["tune", "{path}", "--out", out + ".csv"], "config"),
        (["tune", "--seeds", "{int}", "--out", out + ".csv"], "--seeds"),
        (["tune", "--cycles", "{num}", "--out", out + ".csv"], "--cycles"),
        (["tune", "--out", "{path}"], "--out"),
        (["demo", "--out", "{path}"], "--out"),
    ]


def _bisolver_cases(d: Path) -> list[tuple[list[str], str]]:
    out = str(d / "out")
    run = ["run", "--nu", "0.9", "--ca", "5", "--de", "2", "--level", "1", "--cycles", "0.01", "--no-progress"]
    return [
        (run[:2] + ["{num}"] + run[3:] + ["--out", out + ".h5"], "--nu"),
        (run[:4] + ["{num}"] + run[5:] + ["--out", out + ".h5"], "--ca"),
        (run + ["--lam", "{num}", "--out", out + ".h5"], "--lam"),
        (run + ["--tol", "{num}", "--out", out + ".h5"], "--tol"),
        (run + ["--dt", "{num}", "--out", out + ".h5"], "--dt"),
        (run[:8] + ["{int}"] + run[9:] + ["--out", out + ".h5"], "--level"),
        (run + ["--out", "{path}"], "--out"),
        (["shape", "--nu", "{num}", "--level", "1", "--out", out + ".vtk"], "--nu"),
        (["sweep", "--nu", "0.8", "--ca", "{text}", "--de", "1", "--model", "qs", "--out", out + ".csv"], "--ca"),
        (["sweep", "--nu", "0.8", "--ca", "1", "--de", "{num}", "--model", "qs", "--out", out + ".csv"], "--de"),
        (["plot", "{path}", "--out", out + ".png"], "path"),
    ]


CLI_NUM = st.one_of(st.sampled_from(["nan", "inf", "-inf", "-1", "0", "1e400", "-1e-30", "abc", "", "1e999999",
                                     "9" * 5000]), st.floats(max_value=-1e-6).map(repr))
CLI_INT = st.one_of(st.sampled_from(["-1", "-7", "99999999999999999999", "1.5", "x", "", "9" * 5000]),
                    st.integers(min_value=10 ** 9, max_value=10 ** 12).map(str))
CLI_TEXT = st.one_of(st.sampled_from(["", "foo", "nan:1:3", "1:2:0", "1,,2", "é" * 3000, "\x7f"]),
                     st.text(min_size=1, max_size=5).filter(lambda s: "\x00" not in s))


def _fill(argv: list[str], d: Path, num: str, integer: str, text: str, path_kind: int) -> list[str]:
    paths = [str(d / "missing" / "x.h5"), str(d), str(d / "latin1.toml"), str(d / "deep.toml"),
             str(d / "stack.tif"), str(d / "nope.tif")]
    return [a.replace("{num}", num).replace("{int}", integer).replace("{text}", text)
            .replace("{path}", paths[path_kind % len(paths)]) for a in argv]


def _check_cli(main, prog: str, files: Path, case, num, integer, text, path_kind):
    argv, name = case
    argv = _fill(argv, files, num, integer, text, path_kind)
    if argv == ["tune", str(files / "deep.toml"), "--out", str(files / "out.csv")] and False:
        return
    before = _snapshot(files)
    code, err = _cli(main, argv)
    if code == 0:        # a value that happens to be valid (a real path, a valid number): nothing to check
        for k in ("out.csv", "out.h5", "out.png", "out.vtk"):
            (files / k).unlink(missing_ok=True)
        return
    assert code == 2, (argv[:6], code, err[-500:])
    assert "Traceback" not in err
    assert name in err.splitlines()[-1], (argv[:6], err[-400:])
    assert len(err) < 3 * MAX_MESSAGE, f"{len(err)} characters on stderr"
    assert _snapshot(files) == before          # inputs untouched, no output left behind


@FEW
@given(data=st.data())
def test_stokestrap_cli_refuses_bad_values(files, data):
    from stokestrap.cli import main
    case = data.draw(st.sampled_from(_stokestrap_cases(files)))
    _check_cli(main, "stokestrap", files, case, data.draw(CLI_NUM), data.draw(CLI_INT), data.draw(CLI_TEXT),
               data.draw(st.integers(0, 5)))


@FEW
@given(data=st.data())
def test_bisolver_cli_refuses_bad_values(files, data):
    from bisolver.commands.cli import main
    case = data.draw(st.sampled_from(_bisolver_cases(files)))
    _check_cli(main, "bisolver", files, case, data.draw(CLI_NUM), data.draw(CLI_INT), data.draw(CLI_TEXT),
               data.draw(st.integers(0, 5)))


@pytest.mark.parametrize("argv, name", [
    (["stokestrap", "trap", "--seed", "-1"], "--seed"),
    (["stokestrap", "experiment", "{d}/latin1.toml", "--out", "{d}/e.h5"], "not UTF-8"),
    (["stokestrap", "experiment", "{d}/deep.toml", "--out", "{d}/e.h5"], "nested too deeply"),
    (["stokestrap", "tune", "{d}/huge.toml", "--out", "{d}/t.csv"], "config"),
    (["stokestrap", "analyze", "{d}/stack.tif", "--out", "{d}/stack.tif"], "is the input"),
    (["bisolver", "run", "--nu", "nan", "--out", "{d}/r.h5"], "--nu"),
])
def test_no_traceback_in_a_real_process(files, argv, name):
    """The same through the installed entry points, in a process of their own."""
    mod = {"stokestrap": "stokestrap.cli", "bisolver": "bisolver.commands.cli"}[argv[0]]
    before = _snapshot(files)
    out = subprocess.run([sys.executable, "-m", mod] + [a.replace("{d}", str(files)) for a in argv[1:]],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr[-500:]
    assert "Traceback" not in out.stderr and name in out.stderr.strip().splitlines()[-1], out.stderr[-300:]
    assert len(out.stderr) < 3 * MAX_MESSAGE
    assert _snapshot(files) == before
