"""``stokestrap experiment scene.toml --out exp.h5``: one closed-loop virtual experiment.

Exit codes (README, "Files and exit codes"): 0 trapped to the end, 1 the vesicle escaped the
trap (the record is complete up to the escape), 2 bad input (scene file, output paths), 3 the
simulation stopped for a numerical reason (``bisolver.SimulationError``; the record keeps
every control period before it), 130/143 interrupted (likewise). The record and the figure are
checked before any work: their folder exists, neither exists yet unless --overwrite, neither
is the scene file; a second writer of the record is refused with the first one's process id.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", help="scene TOML file (see data/scenes/)")
    p.add_argument("--out", required=True, help="HDF5 record, written as the run goes")
    p.add_argument("--plot", default=None, help="figure PNG (default: beside --out)")
    p.add_argument("--overwrite", action="store_true", help="replace existing --out / --plot files")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def recorded(out: str | Path) -> str:
    """What a record file holds now, for the message of an interrupted or stopped run."""
    try:
        import h5py
        with h5py.File(out, "r", locking=False) as h:
            n = int(h.attrs.get("n_rows", 0))
        return f"{out} keeps the {n} control period(s) recorded so far (n_rows = {n})"
    except (OSError, KeyError, ValueError):
        return f"{out} was not started (nothing recorded)"


def interrupted(args: argparse.Namespace) -> str:
    return f"{recorded(args.out)}; a virtual experiment does not resume: run it again with --overwrite"


def check_outputs(out: str | Path, plot: str | Path | None, overwrite: bool,
                  inputs: tuple[str | Path, ...] = ()) -> tuple[Path, Path]:
    """The record and figure paths, checked before any work (README rules)."""
    from bisolver import files
    check_output_path = files.check_output_path
    same_file = files.same_file

    out = Path(out)
    png = Path(plot) if plot else out.with_suffix(".png")
    for option, path, suffixes in (("--out", out, (".h5", ".hdf5")), ("--plot", png, (".png", ".pdf", ".svg"))):
        for src in inputs:
            if path.exists() and same_file(path, src):
                raise ValueError(f"{option}: {path} is the input {src}; write the output elsewhere")
        if option == "--out" and path.is_file() and not overwrite:    # (an experiment has no --resume)
            raise ValueError(f"--out: {path} exists; pass --overwrite to replace it")
        check_output_path(path, option if (plot or option == "--out") else "--plot (default: beside --out)",
                          overwrite=overwrite, suffixes=suffixes)
    if same_file(out, png):
        raise ValueError(f"--plot: {png} is also --out")
    return out, png


def run(args: argparse.Namespace) -> int:
    from ..scene import Scene

    scene = Scene.from_toml(args.scene)
    out, png = check_outputs(args.out, args.plot, args.overwrite, inputs=(args.scene,))
    return execute(scene, out, png, not args.no_progress, "experiment")


def execute(scene, out: Path, png: Path, progress: bool, command: str) -> int:
    import bisolver
    from bisolver import files
    atomic_write = files.atomic_write

    from ..experiment import run_experiment
    from ..plots import plot_experiment, summary_line

    try:
        res = run_experiment(scene, out=out, progress=progress)
    except bisolver.SimulationError as exc:
        print(f"stokestrap {command}: the simulation stopped ({exc}); {recorded(out)} (try a finer "
              f"vesicle.level or a smaller vesicle.tol)", file=sys.stderr)
        return 3
    with atomic_write(png) as tmp:      # (the temporary file keeps the suffix: the format)
        plot_experiment(res.series, tmp, title=summary_line(res))
    print(summary_line(res) + f"; record {out}, figure {png}")
    return 0 if res.metrics["trapped"] else 1
