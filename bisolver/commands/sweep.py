"""``bisolver sweep``: regimes over a (Ca, De) grid, resumable, locally or on a Dask cluster.

For a SLURM cluster, start a scheduler with dask-jobqueue (``SLURMCluster(...).scale(n)``)
and pass its address with ``--scheduler``; see docs/sweeps.md.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..ranges import LEVEL_RANGE, NU_RANGE


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--nu", type=float, required=True, help=f"reduced volume, {NU_RANGE[0]:g} <= nu <= {NU_RANGE[1]:g}")
    p.add_argument("--ca", required=True, help="Ca grid: start:stop:count[:log] or a,b,c")
    p.add_argument("--de", required=True, help="De grid: start:stop:count[:log] or a,b,c")
    p.add_argument("--lam", type=float, default=1.0, help="viscosity ratio (default 1)")
    p.add_argument("--cycles", type=float, default=6.0, help="flow cycles per point (default 6)")
    p.add_argument("--level", type=int, default=3,
                   help=f"mesh level for the BI model, {LEVEL_RANGE[0]}..{LEVEL_RANGE[1]} (default 3)")
    p.add_argument("--tol", type=float, default=2e-4,
                   help="BI step tolerance (default 2e-4; near the reorienting/symmetrical line use <= 5e-5, docs/sweeps.md)")
    p.add_argument("--settle-blocks", type=int, default=0,
                   help="BI: after --cycles, up to this many 5-cycle blocks with the slow mode extrapolated "
                        "(bisolver.settle_limit_cycle; default 0)")
    p.add_argument("--model", choices=("bi", "qs"), default="bi",
                   help="bi: boundary integral (default); qs: quasi-spherical theory (seconds)")
    p.add_argument("--out", required=True, help="CSV table; finished points in it are skipped (the sweep resumes)")
    p.add_argument("--plot", default=None, help="also write the phase diagram PNG here (default: none)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --plot file")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--workers", type=int, default=None, help="local processes (default: all cores)")
    g.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://host:8786")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..analysis.sweep import SweepSpec, parse_grid, plot_phase_diagram, run_sweep

    from ..files import check_output_path
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    check_output_path(args.out, "--out", overwrite=True, suffixes=(".csv",))   # an existing table is resumed
    if args.plot:
        check_output_path(args.plot, "--plot", overwrite=args.overwrite, suffixes=(".png", ".pdf", ".svg"))
    spec = SweepSpec(nu=args.nu, Ca=parse_grid(args.ca, "--ca"), De=parse_grid(args.de, "--de"), lam=args.lam,
                     model=args.model, level=args.level, cycles=args.cycles, tol=args.tol,
                     settle_blocks=args.settle_blocks)
    t0 = time.perf_counter()
    table = run_sweep(spec, args.out, workers=args.workers, scheduler=args.scheduler, progress=not args.no_progress)
    if args.plot:
        plot_phase_diagram(table, args.plot)
    counts = table["regime"].value_counts().to_dict()
    summary = ", ".join(f"{k} {v}" for k, v in sorted(counts.items()))
    print(f"sweep: {len(table)} points in {Path(args.out)} ({summary}) in {time.perf_counter() - t0:.1f} s")
    return 0
