"""One rule for every command of both command lines: --no-progress, every option's default in
--help, the nu and level ranges of bisolver.ranges, and a headless backend chosen by the CLI
alone (never by library code)."""
import argparse
import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

import bisolver
from bisolver.commands.cli import COMMANDS as BISOLVER_COMMANDS
from bisolver.subcommands import HelpFormatter
from stokestrap.cli import COMMANDS as STOKESTRAP_COMMANDS

ROOT = Path(__file__).resolve().parents[1]
ALL = [("bisolver.commands", name, mod) for name, (mod, _) in BISOLVER_COMMANDS.items()] + \
      [("stokestrap.commands", name, mod) for name, (mod, _) in STOKESTRAP_COMMANDS.items()]
IDS = [f"{pkg.split('.')[0]}-{name}" for pkg, name, _ in ALL]


def _parser(package: str, module: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=module, formatter_class=HelpFormatter)
    importlib.import_module(f"{package}.{module}").add_arguments(p)
    return p


def _option_blocks(help_text: str) -> dict[str, str]:
    """--option -> its help text (joined lines) from an argparse --help page."""
    blocks, current = {}, None
    for line in help_text.splitlines():
        m = re.match(r"^  (-{1,2}[\w-]+)", line)
        if m:
            current = m.group(1)
            blocks[current] = line
        elif current and line.startswith("    "):
            blocks[current] += " " + line.strip()
        else:
            current = None
    return blocks


@pytest.mark.parametrize("package, name, module", ALL, ids=IDS)
def test_every_command_takes_no_progress(package, name, module):
    p = _parser(package, module)
    assert "--no-progress" in p._option_string_actions, f"{name} lacks --no-progress"
    action = p._option_string_actions["--no-progress"]
    assert action.dest == "no_progress" and isinstance(action, argparse._StoreTrueAction)
    assert "--quiet" not in p.format_help()          # the old spelling is hidden where it is kept


@pytest.mark.parametrize("package, name, module", ALL, ids=IDS)
def test_every_option_in_help_shows_its_default(package, name, module):
    p = _parser(package, module)
    blocks = _option_blocks(p.format_help())
    for action in p._actions:
        if not action.option_strings or action.help == argparse.SUPPRESS or action.required:
            continue
        if isinstance(action, (argparse._StoreTrueAction, argparse._HelpAction)):
            continue
        text = blocks[action.option_strings[0]]
        assert "default" in text.lower(), f"{name} {action.option_strings[0]}: no default in {text!r}"
        if action.default in (None, ""):
            continue
        if isinstance(action.default, (int, float)):
            numbers = [float(x) for x in re.findall(r"(?<![\w.])-?\d+(?:\.\d*)?(?:e-?\d+)?", text)]
            ok = any(abs(x - action.default) <= 1e-12 * max(1.0, abs(action.default)) for x in numbers)
        else:
            ok = str(action.default) in text
        assert ok, f"{name} {action.option_strings[0]}: default {action.default!r} not in {text!r}"


def test_shape_keeps_quiet_as_a_hidden_alias(capsys):
    from bisolver.commands.cli import main
    assert main(["shape", "--nu", "1", "--shape", "sphere", "--level", "1", "--no-relax", "--quiet"]) == 0
    assert "shape: sphere" in capsys.readouterr().out


def test_nu_and_level_ranges_have_one_source(tmp_path, capsys):
    from bisolver.commands.cli import main
    lo, hi = bisolver.NU_RANGE
    lv_lo, lv_hi = bisolver.LEVEL_RANGE
    assert (lo, hi, lv_lo, lv_hi) == (0.55, 1.0, 1, 5)
    below = f"{lo - 0.01:g}"
    for argv in (["run", "--out", str(tmp_path / "x.h5"), "--nu", below],
                 ["shape", "--nu", below, "--no-relax"],
                 ["sweep", "--nu", below, "--ca", "1", "--de", "1", "--model", "qs", "--out", str(tmp_path / "p.csv")],
                 ["accuracy", "--nu", below, "--out", str(tmp_path)]):
        assert main(argv + ["--no-progress"]) == 2, argv
        assert f"[{lo:g}, {hi:g}]" in capsys.readouterr().err, argv
    for argv in (["run", "--out", str(tmp_path / "x.h5"), "--level", str(lv_hi + 1)],
                 ["shape", "--nu", "0.9", "--level", str(lv_hi + 1), "--no-relax"],
                 ["accuracy", "--levels", f"2,{lv_hi + 1}", "--out", str(tmp_path)]):
        assert main(argv + ["--no-progress"]) == 2, argv
        assert f"{lv_lo}..{lv_hi}" in capsys.readouterr().err, argv
    # the scene accepts exactly the same nu range
    import stokestrap
    base = {"vesicle": {"model": "tracer", "radius_um": 5.0}, "protocol": {"eps0_per_s": 1.0, "period_s": 2.0}}
    stokestrap.Scene.from_dict({**base, "vesicle": {**base["vesicle"], "nu": lo}})
    with pytest.raises(ValueError, match="nu"):
        stokestrap.Scene.from_dict({**base, "vesicle": {**base["vesicle"], "nu": lo - 0.01}})


def test_library_code_never_picks_a_matplotlib_backend():
    offenders = []
    for pkg in ("bisolver", "stokestrap"):
        for path in (ROOT / pkg).rglob("*.py"):
            for k, line in enumerate(path.read_text().splitlines(), 1):
                if re.search(r"matplotlib\.use\(|plt\.switch_backend\(", line):
                    offenders.append(f"{path.relative_to(ROOT)}:{k}")
    assert not offenders, offenders


def test_the_command_line_alone_picks_agg():
    """A command run with no MPLBACKEND draws with Agg; importing the library picks nothing."""
    code = ("import os, sys; os.environ.pop('MPLBACKEND', None)\n"
            "import bisolver, stokestrap, matplotlib\n"
            "from bisolver.analysis import plots\n"
            "from stokestrap import plots as sp\n"
            "assert 'MPLBACKEND' not in os.environ\n"
            "from bisolver.subcommands import headless_backend\n"
            "sys.modules.pop('matplotlib.pyplot', None)\n"
            "headless_backend(); print(os.environ.get('MPLBACKEND'))\n")
    env = {k: v for k, v in __import__("os").environ.items() if k != "MPLBACKEND"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT)
    # matplotlib was imported above, so the dispatcher leaves the backend alone ...
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "None"
    code2 = ("import os; os.environ.pop('MPLBACKEND', None)\n"
             "from bisolver.subcommands import headless_backend; headless_backend()\n"
             "import matplotlib; print(matplotlib.get_backend())\n")
    out = subprocess.run([sys.executable, "-c", code2], capture_output=True, text=True, env=env, cwd=ROOT)
    assert out.stdout.strip().lower() == "agg", out.stderr   # ... and picks Agg before it is imported


def test_gitignore_covers_what_the_demo_and_the_readme_commands_write():
    import shutil
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    readme = (ROOT / "README.md").read_text()
    table = readme[readme.index("## What you can run"):readme.index("### Files and exit codes")]
    names = set(re.findall(r"--out (\w[\w.]*)", table)) | {"demo.h5", "demo.png", "exp.png", "tuning.png", "run.png",
                                                           "run.xdmf.h5", "run.h5.lock", "accuracy.csv",
                                                           "accuracy.md", "accuracy.png", ".demo.123.partial.png"}
    assert {"exp.h5", "tuning.csv", "table.csv", "vesicle.vtk", "run.h5", "run.png", "run.xdmf", "phase.csv"} <= names
    out = subprocess.run(["git", "check-ignore", "--no-index", *sorted(names)], cwd=ROOT, capture_output=True, text=True)
    ignored = set(out.stdout.split())
    assert names <= ignored, f"not ignored: {sorted(names - ignored)}"
    tracked = subprocess.run(["git", "check-ignore", "--no-index", "docs/accuracy.md", "data/tune/default.toml"],
                             cwd=ROOT, capture_output=True, text=True).stdout.split()
    assert not tracked        # the tracked docs table of the same name is not hidden
