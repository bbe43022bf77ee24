"""``bisolver plot run.h5 --out run.png``: the summary figure of a trajectory file."""
from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", help="trajectory HDF5 file written by bisolver run")
    p.add_argument("--out", default=None, help="PNG to write (default: beside the input)")
    p.add_argument("--snapshots", default=None,
                   help="also write 8 shape snapshots over the last cycle here (default: none); warns when "
                        "the file holds fewer")
    p.add_argument("--overwrite", action="store_true", help="replace existing --out / --snapshots files")
    p.add_argument("--no-progress", action="store_true",
                   help="accepted as by every command (plot is quick and shows no progress bar)")


def run(args: argparse.Namespace) -> int:
    from ..analysis.plots import plot_snapshots, plot_trajectory
    from ..dynamics.trajectory import Trajectory

    src = Path(args.path)
    if not src.is_file():
        raise ValueError(f"path: no such file {src}")
    try:
        traj = Trajectory.from_hdf5(src)
    except (OSError, KeyError) as exc:
        raise ValueError(f"path: {src} is not a trajectory file ({exc})") from None
    if len(traj) < 2:
        raise ValueError(f"path: {src} holds {len(traj)} row(s); nothing to plot")
    from ..files import check_output_path
    out = Path(args.out) if args.out else src.with_suffix(".png")
    figures = (".png", ".pdf", ".svg")
    check_output_path(out, "--out", overwrite=args.overwrite, suffixes=figures)
    if args.snapshots:
        check_output_path(args.snapshots, "--snapshots", overwrite=args.overwrite, suffixes=figures)
    plot_trajectory(traj, out)
    msg = f"plot: {len(traj)} rows, t = {traj.t[0]:.4g}..{traj.t[-1]:.4g} -> {out}"
    if args.snapshots:
        import sys
        import warnings
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UserWarning)
            plot_snapshots(traj, args.snapshots)
        for w in caught:
            print(f"bisolver plot: warning: {w.message}", file=sys.stderr)
        msg += f" and {args.snapshots}"
    print(msg)
    return 0
