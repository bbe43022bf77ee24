"""Critical capillary number of the dumbbell transition in steady planar extension (issue 19).

Run: ``python benchmarks/dumbbell_critical_ca.py [--nu 0.69] [--lo 2] [--hi 12] [--width 0.5]``

A vesicle of reduced volume nu (equilibrium prolate, long axis along x, one end lengthened by
the asymmetric seed ``--seed``) is put into planar
extension grad_u = Ca diag(1, -1, 0), lambda = 1, with the remeshing solver (level 3 start).
Each run ends as

* ``steady``: from t = 2 on, the length lx changed by less than ``--steady-tol`` (relative)
  over the last 0.5 time units (the shape settled);
* ``stretching``: lx passed ``--stretch-factor`` x its initial value (no steady shape: the
  dumbbell transition), or the run stopped with a SimulationError at a length beyond 1.5 x;
* ``undecided``: neither by ``--t-max``.

Bisection on [lo, hi] (lo must be steady, hi stretching) to a bracket narrower than --width.
Printed per run: Ca, outcome, t, lx/lx0, the end asymmetry (V+ - V-)/(V+ + V-) (an asymmetric
dumbbell has |asymmetry| well above 0), vertices, remeshes, CPU seconds. Kumar et al. 2020
(the paper's ref.) measured Ca_c ~ 5.3 at nu = 0.69.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import bisolver
from bisolver.surface.asymmetry import end_asymmetry
from bisolver.surface.extents import surface_lengths


def seeded(v, eps: float):
    """The vesicle with one end lengthened and the other shortened, x -> x + eps x^2 / (lx / 2)
    (an asymmetric seed; a mesh symmetric about x = 0 would otherwise need numerical noise to
    start the asymmetric instability)."""
    x = v.vertices.copy()
    half = 0.5 * (x[:, 0].max() - x[:, 0].min())
    x[:, 0] += eps * x[:, 0] ** 2 / half
    return bisolver.Vesicle(vertices=x, faces=v.faces)


def run_case(nu: float, Ca: float, level: int, tol: float, t_max: float, steady_tol: float,
             stretch_factor: float, seed: float = 0.0, chunk: float = 0.05) -> dict:
    v = seeded(bisolver.make_vesicle(nu=nu, level=level), seed)
    st = bisolver.Stepper(v, 1.0, bisolver.SolverSettings(remesh=True, tol=tol), Ca=Ca)
    flow = bisolver.PlanarExtension(Ca)
    lx0 = surface_lengths(v.vertices, v.faces)[0]
    history = [(0.0, lx0)]
    c0 = time.process_time()
    outcome, t = "undecided", 0.0
    try:
        while t < t_max - 1e-12:
            out = st.advance(flow, t, min(t_max, t + chunk))
            t = out.t
            lx = surface_lengths(out.vesicle.vertices, out.vesicle.faces)[0]
            history.append((t, lx))
            if lx > stretch_factor * lx0:
                outcome = "stretching"
                break
            back = [L for (s, L) in history if s <= t - 0.5 + 1e-9]
            if back and t >= min(t_max, 2.0) and abs(lx / back[-1] - 1.0) < steady_tol:
                outcome = "steady"
                break
    except bisolver.SimulationError as exc:
        lx = history[-1][1]
        outcome = "stretching" if lx > 1.5 * lx0 else f"failed ({exc.reason[:60]})"
    ves = st.vesicle
    return {"Ca": Ca, "outcome": outcome, "t": t, "lx_ratio": history[-1][1] / lx0,
            "asymmetry": end_asymmetry(ves.vertices, ves.faces), "N": len(ves.vertices),
            "remeshes": len(st.remesh_events), "cpu_s": time.process_time() - c0}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--nu", type=float, default=0.69)
    p.add_argument("--lo", type=float, default=2.0, help="a Ca expected steady")
    p.add_argument("--hi", type=float, default=12.0, help="a Ca expected stretching")
    p.add_argument("--width", type=float, default=0.5, help="stop when hi - lo is below this")
    p.add_argument("--level", type=int, default=3)
    p.add_argument("--tol", type=float, default=1e-3)
    p.add_argument("--t-max", type=float, default=6.0, help="longest run (time units mu a^3/kappa)")
    p.add_argument("--steady-tol", type=float, default=2e-3)
    p.add_argument("--stretch-factor", type=float, default=2.0)
    p.add_argument("--seed", type=float, default=0.02, help="asymmetric seed eps (see seeded)")
    p.add_argument("--scan", default="", help="comma-separated Ca values: run these instead of the bisection")
    a = p.parse_args()
    print(f"## Dumbbell transition in planar extension: nu = {a.nu}, lambda = 1, level {a.level} + remeshing, "
          f"tol {a.tol}")
    print(f"{'Ca':>7} {'outcome':>12} {'t':>6} {'lx/lx0':>7} {'asymmetry':>9} {'N':>6} {'remeshes':>8} {'cpu':>7}")

    def show(r: dict) -> None:
        print(f"{r['Ca']:>7.3f} {r['outcome']:>12} {r['t']:>6.2f} {r['lx_ratio']:>7.3f} {r['asymmetry']:>+9.3f} "
              f"{r['N']:>6} {r['remeshes']:>8} {r['cpu_s']:>6.0f}s", flush=True)

    kw = dict(level=a.level, tol=a.tol, t_max=a.t_max, steady_tol=a.steady_tol, stretch_factor=a.stretch_factor,
              seed=a.seed)
    if a.scan:
        for Ca in (float(x) for x in a.scan.split(",")):
            show(run_case(a.nu, Ca, **kw))
        return
    lo, hi = a.lo, a.hi
    for Ca, want in ((lo, "steady"), (hi, "stretching")):
        r = run_case(a.nu, Ca, **kw)
        show(r)
        if r["outcome"] != want:
            print(f"Ca = {Ca} is {r['outcome']}, not {want}: widen the bracket")
            return
    while hi - lo > a.width:
        mid = 0.5 * (lo + hi)
        r = run_case(a.nu, mid, **kw)
        show(r)
        if r["outcome"] == "steady":
            lo = mid
        elif r["outcome"] == "stretching":
            hi = mid
        else:
            print(f"Ca = {mid:.3f} {r['outcome']}: bisection stops")
            break
    print(f"critical Ca in [{lo:.3f}, {hi:.3f}] (Kumar et al. 2020: ~5.3 at nu = 0.69)")


if __name__ == "__main__":
    main()
