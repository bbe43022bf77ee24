"""``stokestrap experiment scene.toml --out exp.h5``: one closed-loop virtual experiment."""
from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", help="scene TOML file (see data/scenes/)")
    p.add_argument("--out", required=True, help="HDF5 record, written as the run goes")
    p.add_argument("--plot", default=None, help="figure PNG (default: beside --out)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..scene import Scene

    scene = Scene.from_toml(args.scene)
    return execute(scene, Path(args.out), args.plot, not args.no_progress)


def execute(scene, out: Path, plot: str | None, progress: bool) -> int:
    from ..experiment import run_experiment
    from ..plots import plot_experiment, summary_line

    res = run_experiment(scene, out=out, progress=progress)
    png = Path(plot) if plot else out.with_suffix(".png")
    plot_experiment(res.series, png, title=summary_line(res))
    print(summary_line(res) + f"; record {out}, figure {png}")
    return 0 if res.metrics["trapped"] else 1
