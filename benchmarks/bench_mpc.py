"""MPC solve time against horizon for each QP route (casadi plugins), on the closed loop.

Each row: one formulation x solver x horizon N, run on the trap at the largest experimental
strain rate (T = 2 s, one cycle plus the settling phase, lagged regulators, 0.02 um noise), so
the QPs are the warm-started sequence a real loop solves. Times are per controller call (casadi
evaluation of the QP data plus the solver), measured in this run: wall clock (median, p95,
max) and this thread's CPU time (cpu_med, cpu_max), which excludes preemption by other
processes on a shared machine.
"ipopt" is the general interior-point NLP route (what do-mpc uses) on the same problem.

    python benchmarks/bench_mpc.py [--horizons 5 10 20 40] [--quick]
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from stokestrap.control.mpc import MPCConfig
from stokestrap.trap import LARGEST_EPS0_PER_S, run_trap

ROUTES = [("condensed", "qpoases"), ("condensed", "qrqp"), ("condensed", "osqp"), ("condensed", "proxqp"),
          ("condensed", "highs"), ("condensed", "ipopt"), ("sparse", "osqp"), ("sparse", "qrqp"),
          ("sparse", "proxqp"), ("sparse", "qpoases")]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizons", type=int, nargs="+", default=[5, 10, 20, 40])
    ap.add_argument("--quick", action="store_true", help="half a cycle per row")
    ap.add_argument("--skip-ms", type=float, default=40.0, help="skip longer horizons once a route's median exceeds this")
    args = ap.parse_args()
    cycles = 0.5 if args.quick else 1.0
    print(f"MPC solve time per step, T = 2 s, eps0 = {LARGEST_EPS0_PER_S} 1/s, lagged regulators; "
          f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f}")
    head = f"{'formulation':<10} {'solver':<8} {'N':>3} {'build_s':>7} {'median_ms':>9} {'p95_ms':>8} {'max_ms':>8} {'cpu_med':>7} {'cpu_max':>7} {'fail':>4} {'rms_um':>7} {'eps_err':>8}"
    print(head)
    print("-" * len(head))
    for form, solver in ROUTES:
        for N in args.horizons:
            cfg = MPCConfig(horizon=N, solver=solver, formulation=form)
            t0 = time.perf_counter()
            res = run_trap(period_s=2.0, eps0_per_s=LARGEST_EPS0_PER_S, cycles=cycles, controller="mpc", mpc=cfg, seed=0)
            m = res.metrics
            wall = time.perf_counter() - t0
            build = wall - res.solve_ms.sum() / 1e3
            print(f"{form:<10} {solver:<8} {N:>3} {build:>7.2f} {m['mpc_solve_ms_median']:>9.3f} {m['mpc_solve_ms_p95']:>8.3f} "
                  f"{m['mpc_solve_ms_max']:>8.3f} {m['mpc_solve_cpu_ms_median']:>7.3f} {m['mpc_solve_cpu_ms_max']:>7.3f} {m['solver_failures']:>4d} {m['rms_position_error_um']:>7.4f} "
                  f"{m['strain_rate_rel_rms_error']:>8.5f}", flush=True)
            if m["mpc_solve_ms_median"] > args.skip_ms:
                print(f"{form:<10} {solver:<8} {'':>3} (longer horizons skipped: median above {args.skip_ms} ms)")
                break


if __name__ == "__main__":
    main()
