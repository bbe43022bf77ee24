"""``bisolver accuracy``: the accuracy-versus-cost table of the solver (docs/accuracy.md)."""
from __future__ import annotations

import argparse
import time

from ..ranges import LEVEL_RANGE, NU_RANGE, check_level, check_nu


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--nu", type=float, default=0.9, help=f"reduced volume, {NU_RANGE[0]:g} <= nu <= {NU_RANGE[1]:g}")
    p.add_argument("--ca", type=float, default=10.0, help="capillary number Ca > 0")
    p.add_argument("--de", type=float, default=1.0, help="Deborah number De > 0")
    p.add_argument("--lam", type=float, default=1.0, help="viscosity ratio mu_in/mu_out >= 0")
    p.add_argument("--cycles", type=float, default=1.0, help="flow cycles per run > 0")
    p.add_argument("--levels", default="2,3,4",
                   help=f"mesh levels, comma separated ({LEVEL_RANGE[0]}..{LEVEL_RANGE[1]}; the finest is the reference)")
    p.add_argument("--tols", default="1e-2,1e-3,1e-4", help="step tolerances, comma separated (the smallest is the reference)")
    p.add_argument("--out", default=".", help="existing folder for accuracy.csv, accuracy.md, accuracy.png "
                                                "(default: the current one; docs/accuracy.md is made with --out docs)")
    p.add_argument("--overwrite", action="store_true", help="replace existing accuracy.* files in --out")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..analysis.accuracy import AccuracyCase, accuracy_table, write_accuracy_outputs

    try:
        levels = [int(x) for x in args.levels.split(",")]
        tols = [float(x) for x in args.tols.split(",")]
    except ValueError:
        raise ValueError("--levels must be integers and --tols numbers, comma separated") from None
    if not levels:
        raise ValueError(f"--levels must name at least one level, got {args.levels!r}")
    for lv in levels:
        check_level(lv, "--levels")
    check_nu(args.nu, "--nu")
    import math
    for name in ("ca", "de", "cycles"):
        if not (math.isfinite(getattr(args, name)) and getattr(args, name) > 0):
            raise ValueError(f"--{name} must be > 0, got {getattr(args, name)}")
    if not (math.isfinite(args.lam) and args.lam >= 0):
        raise ValueError(f"--lam must be >= 0, got {args.lam}")
    if any(not 0 < t < 1 for t in tols):
        raise ValueError(f"--tols must lie in (0, 1), got {args.tols}")
    from pathlib import Path

    from ..files import OutputError, check_output_path
    if not Path(args.out).is_dir():
        raise OutputError(f"--out: folder {args.out} does not exist (create it first)")
    for name in ("accuracy.csv", "accuracy.md", "accuracy.png"):
        check_output_path(Path(args.out) / name, "--out", overwrite=args.overwrite)
    case = AccuracyCase(nu=args.nu, Ca=args.ca, De=args.de, lam=args.lam, cycles=args.cycles)
    t0 = time.perf_counter()
    table = accuracy_table(case, levels, tols, progress=not args.no_progress)
    paths = write_accuracy_outputs(table, args.out, case)
    best = table[~table["reference"]].sort_values("wall_s")
    print(f"accuracy: {len(table)} runs in {time.perf_counter() - t0:.1f} s; table {paths['md']}, plot {paths['png']}; "
          f"cheapest run D error {best['D_err'].iloc[0]:.2g} in {best['wall_s'].iloc[0]:.2g} s")
    return 0
