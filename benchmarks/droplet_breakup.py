"""Critical capillary number Ca_c of a clean drop in steady planar extension, by bisection.

Run:  python benchmarks/droplet_breakup.py [--lams 1,0.1] [--levels 3] [--lo 0.08] [--hi 0.25]
                                           [--width 0.0025] [--no-confirm] [--quick] [--at CA,CA]
                                           [--remesh F] [--t-max-tau 100]
One thread. grad_u = Ca diag(1, -1, 0), Ca = mu_out G a / gamma (G the extension rate, a the
radius), time in mu_out a / gamma. Each drop starts spherical and is classified by
bisolver.analysis.breakup.classify_run (tau the l = 2 relaxation time):

* steady: at t >= 30 tau, D changed by less than 5e-4 over the last 5 tau;
* breaking: L/B = (1 + D)/(1 - D) reached 3 (--lb-break), or the fixed mesh failed
  (SimulationError) after D had passed 0.4;
* undecided: neither by 100 tau (ends the bisection).

The bracket [lo, hi] is halved until narrower than --width. Then (unless --no-confirm) the
largest steady Ca is run again to 100 tau without stopping early, against critical slowing
down. Prints one Markdown row per run (time to the outcome in tau, D at the end and its
largest value, the drift of D over the last 5 tau, steps, CPU s) and a summary table per
(lambda, level): bracket, largest steady D and L/B, runs, steps, CPU s.

--remesh F: the drop's mesh follows its shape (edges at most F x the local radius of curvature;
0.15 is simulate(..., remesh=True)); --levels is then the starting icosphere.
--quick: level 2, lambda 1, bracket from 0.05, width 0.01, no confirmation run. --at: classify
those Ca only, without bisection (to check a bracket on another mesh: --levels 4 --at 0.1,0.115);
with three or more breaking runs among them it also prints the saddle-node fit of their times to
L/B 3 and, if --lb-break is larger, to it, and the apparent Ca_c for a finite observation time
(``analysis.breakup.saddle_node_fit``).
The lambda = 0.1 runs at level 3 overshoot to L/B 2.9 and settle, so L/B = 3 does not separate
the outcomes there (docs/droplets.md, "Breakup in steady planar extension").
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse   # noqa: E402
from dataclasses import replace   # noqa: E402

import numpy as np   # noqa: E402

from bisolver.analysis.breakup import (BreakupCriteria, BreakupRun, bisect_critical_ca, classify_run,  # noqa: E402
                                      saddle_node_fit)
from bisolver.dynamics.droplet_run import DropletSettings  # noqa: E402
from bisolver.surface.remesh import RemeshSettings  # noqa: E402


def row(r: BreakupRun) -> str:
    drift = "" if r.drift != r.drift else f"{r.drift:+.1e}"
    return (f"| {r.lam:g} | {r.level} | {r.Ca:.5f} | {r.outcome} | {r.reason} | {r.t_end / r.tau:.1f} | {r.D_end:.4f} "
            f"| {r.D_max:.4f} | {drift} | {r.steps} | {r.cpu_s:.0f} |")


WINDOWS_TAU = (20, 30, 40, 60, 100)   # observation times for the apparent Ca_c


def print_slowing_down(runs: list[BreakupRun], thresholds: tuple[float, ...] = (3.0,)) -> None:
    """With three or more breaking runs past L/B = lb: for each threshold lb, the saddle-node fit
    t = A (Ca - Ca_c)^(-1/2) + t0 of their times to lb, and the Ca_c an observer would find who
    watches each drop for T tau (the same Ca_c from two thresholds: the fit sees the bottleneck,
    not the threshold)."""
    for lb in thresholds:
        past = [(r.Ca, t) for r in runs if r.outcome == "breaking" and np.isfinite(t := r.time_to(lb))]
        if len(past) < 3:
            continue
        fit = saddle_node_fit([c for c, _ in past], [t for _, t in past])
        print(f"\nsaddle-node fit through the {len(past)} runs past L/B {lb:g}: Ca_c = {fit.Ca_c:.4f}, "
              f"A = {fit.A:.3f}, t0 = {fit.t0:.2f} tau, rms {fit.rms:.2g} tau")
        print("| watched for (tau) | " + " | ".join(f"{w:g}" for w in WINDOWS_TAU) + " |\n|"
              + " --- |" * (len(WINDOWS_TAU) + 1))
        print("| apparent Ca_c | " + " | ".join(f"{fit.apparent_critical_ca(w):.4f}" for w in WINDOWS_TAU) + " |",
              flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--lams", default="1,0.1", help="viscosity ratios, comma-separated")
    ap.add_argument("--levels", default="3", help="icosphere levels, comma-separated (3: 642 vertices)")
    ap.add_argument("--lo", type=float, default=0.08, help="start of the bracket (must be steady)")
    ap.add_argument("--hi", type=float, default=0.25, help="end of the bracket (must break)")
    ap.add_argument("--width", type=float, default=0.0025, help="stop when the bracket is narrower")
    ap.add_argument("--no-confirm", action="store_true", help="skip the 100 tau rerun of the largest steady Ca")
    ap.add_argument("--quick", action="store_true", help="level 2, lambda 1, lo 0.05, width 0.01, no confirmation")
    ap.add_argument("--lb-break", type=float, default=3.0, help="L/B that counts as breaking")
    ap.add_argument("--at", default="", help="only classify these Ca (comma-separated) at each level and lambda")
    ap.add_argument("--remesh", type=float, default=None, metavar="FRACTION",
                    help="remesh the drop, edges at most FRACTION x the local radius of curvature (0.15: "
                         "simulate(..., remesh=True)); default: the fixed icosphere")
    ap.add_argument("--t-max-tau", type=float, default=100.0, help="undecided after this many relaxation times")
    a = ap.parse_args()
    if a.quick:
        a.lams, a.levels, a.lo, a.width, a.no_confirm = "1", "2", 0.05, 0.01, True
    crit = BreakupCriteria(lb_break=a.lb_break, t_max_tau=a.t_max_tau)
    st = None if a.remesh is None else DropletSettings(remesh=RemeshSettings(curvature_fraction=a.remesh))
    print("| lambda | level | Ca | outcome | reason | t / tau | D end | D max | dD last 5 tau | steps | CPU s |\n|"
          + " --- |" * 11, flush=True)
    summary = []
    if a.at:
        for level in (int(x) for x in a.levels.split(",")):
            for lam in (float(x) for x in a.lams.split(",")):
                runs = []
                for Ca in (float(x) for x in a.at.split(",")):
                    runs.append(classify_run(Ca, lam, level, crit, st))
                    print(row(runs[-1]), flush=True)
                print_slowing_down(runs, tuple(sorted({3.0, a.lb_break})))
        return
    for level in (int(x) for x in a.levels.split(",")):
        for lam in (float(x) for x in a.lams.split(",")):
            lo, hi, runs = bisect_critical_ca(lam, a.lo, a.hi, a.width, level, crit, st,
                                              on_run=lambda r: print(row(r), flush=True))
            if not a.no_confirm:
                r = classify_run(lo, lam, level, replace(crit, t_min_tau=crit.t_max_tau), st)
                r.reason = "confirmation: " + r.reason
                print(row(r), flush=True)
                runs.append(r)
                if r.outcome != "steady":
                    print(f"\nconfirmation failed: Ca = {lo:g} is {r.outcome} at 100 tau", flush=True)
            steady = [r for r in runs if r.outcome == "steady" and r.Ca == lo]
            D = max(r.D_end for r in steady)
            summary.append(f"| {lam:g} | {level} | {lo:.5f} - {hi:.5f} | {0.5 * (lo + hi):.4f} +- {0.5 * (hi - lo):.4f} "
                           f"| {D:.4f} | {(1 + D) / (1 - D):.3f} | {len(runs)} | {sum(r.steps for r in runs)} "
                           f"| {sum(r.cpu_s for r in runs):.0f} |")
    print("\n| lambda | level | bracket (steady - breaking) | Ca_c | largest steady D | its L/B | runs | steps | CPU s |\n|"
          + " --- |" * 9)
    print("\n".join(summary), flush=True)


if __name__ == "__main__":
    main()
