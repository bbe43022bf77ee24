"""``stokestrap tune [file.toml] --out tuning.csv``: controller tuning study (CSV + PNG)."""
from __future__ import annotations

import argparse
import time
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", nargs="?", default=None,
                   help="TOML with [trap], [tune], [mpc], [pi] tables (docs/tuning.md); built-in defaults if omitted")
    p.add_argument("--out", default="tuning.csv", help="CSV table to write (default tuning.csv; the plot goes beside it as .png)")
    p.add_argument("--seeds", type=int, default=None,
                   help="override: average each point over this many seeds (default: the config's, 1 built in)")
    p.add_argument("--cycles", type=float, default=None, help="override: LAOE cycles per run (default: the config's, 2 built in)")
    p.add_argument("--workers", type=int, default=None,
                   help="local processes running the points (default: all cores; 1 runs them in this process; "
                        "the solver_ms columns are wall clock and grow with the load, solver_cpu_ms do not)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing table and figure")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


MAX_SEEDS = 1000


def interrupted(args: argparse.Namespace) -> str:
    return (f"nothing was written ({args.out} and its figure are written when every run is done, and older ones "
            f"are left as they were); run the same command again")


def run(args: argparse.Namespace) -> int:
    from bisolver import files
    atomic_write = files.atomic_write
    check_output_path = files.check_output_path
    same_file = files.same_file

    from ..tuning import TuneConfig, plot_tuning, run_tuning

    if args.config is not None:
        path = Path(args.config)
        if not path.is_file():
            raise ValueError(f"config: no such file {str(path)[:300]!r}")
        try:
            cfg = TuneConfig.from_toml(path)
        except (OSError, ValueError) as exc:
            raise ValueError(f"config: {exc}") from None
    else:
        cfg = TuneConfig()
    if args.seeds is not None:
        if not 1 <= args.seeds <= MAX_SEEDS:
            raise ValueError(f"--seeds: must be in [1, {MAX_SEEDS}], got {args.seeds}")
        cfg.seeds = list(range(args.seeds))
    if args.cycles is not None:
        try:
            cfg = TuneConfig(**{**cfg.__dict__, "trap": {**cfg.trap, "cycles": args.cycles}})
        except (TypeError, ValueError) as exc:
            raise ValueError(f"--cycles: {str(exc).removeprefix('cycles: ')}") from None
    cfg.check_size()
    out = Path(args.out)
    png = out.with_suffix(".png")
    for option, p, suffixes in (("--out", out, (".csv",)), ("--out (its figure)", png, (".png",))):
        if args.config is not None and p.exists() and same_file(p, args.config):
            raise ValueError(f"{option}: {p} is the config file; write the output elsewhere")
        check_output_path(p, option, overwrite=args.overwrite, suffixes=suffixes)
    t0 = time.perf_counter()
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {args.workers}")
    df = run_tuning(cfg, progress=not args.no_progress, workers=args.workers)
    with atomic_write(out) as tmp:
        df.to_csv(tmp, index=False)
    with atomic_write(png) as tmp:
        plot_tuning(df, tmp)
    base = df[df.study == "baseline"].set_index("controller")
    mpc, pi = base.loc["mpc"], base.loc["pi"]
    print(f"stokestrap tune: {len(df)} runs in {time.perf_counter() - t0:.1f} s -> {out}, {png}; baseline "
          f"MPC rms {mpc.rms_position_error_um:.4f} um / strain {100 * mpc.strain_rate_rel_rms_error:.2f} % vs "
          f"PI {pi.rms_position_error_um:.4f} um / {100 * pi.strain_rate_rel_rms_error:.2f} %")
    return 0
