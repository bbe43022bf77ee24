"""``stokestrap trap``: one closed-loop trap run with a point vesicle; prints its metrics."""
from __future__ import annotations

import argparse
import json
import time


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--period", type=float, default=2.0, help="LAOE period T (s)")
    p.add_argument("--eps0", type=float, default=1.0, help="strain-rate amplitude (1/s)")
    p.add_argument("--cycles", type=float, default=3.0, help="number of LAOE cycles")
    p.add_argument("--radius", type=float, default=10.0, help="vesicle radius (um)")
    p.add_argument("--controller", default="mpc", help="mpc | pi | none")
    p.add_argument("--regulators", default="lagged", help="lagged (20 ms rise, 300 ms settle) | ideal")
    p.add_argument("--noise", type=float, default=0.02, help="centroid noise, 1 sigma per axis (um)")
    p.add_argument("--seed", type=int, default=0, help="random seed")
    p.add_argument("--control-period", type=float, default=0.030, help="control period (s)")
    p.add_argument("--latency", type=float, default=0.020, help="image-to-actuation latency (s)")
    p.add_argument("--horizon", type=int, default=None, help="MPC horizon (steps; default: MPCConfig's, 10)")
    p.add_argument("--solver", default=None,
                   help="MPC QP solver: qpoases | osqp | qrqp | proxqp | highs | ipopt (default: MPCConfig's, qpoases)")
    p.add_argument("--pressure-noise", type=float, default=0.0, help="pressure noise (Pa)")
    p.add_argument("--json", action="store_true", help="print the metrics as JSON")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


# TrapConfig / MPCConfig field -> the option that sets it (messages name the option)
OPTIONS = {"period_s": "--period", "eps0_per_s": "--eps0", "cycles": "--cycles", "radius_um": "--radius",
           "controller": "--controller", "regulators": "--regulators", "centroid_noise_um": "--noise",
           "seed": "--seed", "control_period_s": "--control-period", "latency_s": "--latency",
           "pressure_noise_pa": "--pressure-noise", "horizon": "--horizon", "solver": "--solver"}


def interrupted(args: argparse.Namespace) -> str:
    return "nothing was written (the trap run only prints its metrics); run the same command again"


def run(args: argparse.Namespace) -> int:
    from ..control.mpc import MPCConfig
    from ..trap import TrapConfig, run_trap

    mpc_kw = {}
    if args.horizon is not None:
        mpc_kw["horizon"] = args.horizon
    if args.solver is not None:
        mpc_kw["solver"] = args.solver
    try:
        cfg = TrapConfig(period_s=args.period, eps0_per_s=args.eps0, cycles=args.cycles, radius_um=args.radius,
                         controller=args.controller, regulators=args.regulators, centroid_noise_um=args.noise,
                         seed=args.seed, control_period_s=args.control_period, latency_s=args.latency,
                         pressure_noise_pa=args.pressure_noise, mpc=MPCConfig(**mpc_kw))
    except ValueError as exc:
        name, _, rest = str(exc).partition(":")
        raise ValueError(f"{OPTIONS[name]} ({name}):{rest}" if name in OPTIONS and rest else str(exc)) from None
    from tqdm.auto import tqdm

    n_steps = int(round(cfg.settle_s / cfg.control_period_s)) + int(round(cfg.cycles * cfg.period_s / cfg.control_period_s))
    t0 = time.perf_counter()
    with tqdm(total=n_steps, desc="trap", unit="step", disable=args.no_progress, leave=False) as bar:
        m = run_trap(config=cfg, on_step=lambda step: bar.update(1)).metrics
    wall = time.perf_counter() - t0
    if args.json:
        print(json.dumps(m, indent=1, default=float))
    else:
        for k, v in m.items():
            print(f"{k:<36} {v:.6g}" if isinstance(v, float) else f"{k:<36} {v}")
    print(f"stokestrap trap: {args.controller} T={args.period:g} s eps0={args.eps0:g} 1/s, "
          f"{'trapped' if m['trapped'] else 'ESCAPED'}, rms {m['rms_position_error_um']:.4f} um, "
          f"strain error {100 * m['strain_rate_rel_rms_error']:.2f} %, {wall:.1f} s")
    return 0
