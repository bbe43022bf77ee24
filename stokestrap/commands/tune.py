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
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..tuning import TuneConfig, plot_tuning, run_tuning

    if args.config is not None:
        path = Path(args.config)
        if not path.is_file():
            raise ValueError(f"config: no such file {str(path)!r}")
        try:
            cfg = TuneConfig.from_toml(path)
        except (OSError, ValueError) as exc:
            raise ValueError(f"config: {exc}") from None
    else:
        cfg = TuneConfig()
    if args.seeds is not None:
        if args.seeds < 1:
            raise ValueError(f"--seeds: must be >= 1, got {args.seeds}")
        cfg.seeds = list(range(args.seeds))
    if args.cycles is not None:
        cfg = TuneConfig(**{**cfg.__dict__, "trap": {**cfg.trap, "cycles": args.cycles}})
    out = Path(args.out)
    if out.suffix.lower() != ".csv":
        raise ValueError(f"--out: must end in .csv, got {str(out)!r}")
    out.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers: must be >= 1, got {args.workers}")
    df = run_tuning(cfg, progress=not args.no_progress, workers=args.workers)
    df.to_csv(out, index=False)
    png = out.with_suffix(".png")
    plot_tuning(df, png)
    base = df[df.study == "baseline"].set_index("controller")
    mpc, pi = base.loc["mpc"], base.loc["pi"]
    print(f"stokestrap tune: {len(df)} runs in {time.perf_counter() - t0:.1f} s -> {out}, {png}; baseline "
          f"MPC rms {mpc.rms_position_error_um:.4f} um / strain {100 * mpc.strain_rate_rel_rms_error:.2f} % vs "
          f"PI {pi.rms_position_error_um:.4f} um / {100 * pi.strain_rate_rel_rms_error:.2f} %")
    return 0
