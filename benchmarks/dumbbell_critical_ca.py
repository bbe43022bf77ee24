"""Critical capillary number of the dumbbell transition in steady planar extension (issue 19).

Run: ``python benchmarks/dumbbell_critical_ca.py [--nu 0.69] [--lo 2] [--hi 12] [--width 0.5]``

A vesicle of reduced volume nu (equilibrium prolate, long axis along x, one end lengthened by
the asymmetric seed ``--seed``) is put into planar
extension grad_u = Ca diag(1, -1, 0), lambda = 1, with the remeshing solver (level 3 start).
The length lx and the end asymmetry (V+ - V-)/(V+ + V-) are sampled every 0.25 time units.
Each run ends as

* ``dumbbell``: |asymmetry| passed ``--asym-dumbbell`` (one end bulb grows at the expense of
  the other: the asymmetric dumbbell transition);
* ``stretching``: lx passed ``--stretch-factor`` x its initial value, or the run stopped with
  a SimulationError at a length beyond 1.5 x;
* ``steady``: from t = ``--steady-after`` on, over the last ``--window`` time units lx changed
  by less than ``--steady-tol`` (relative) and the asymmetry by less than ``--asym-tol``
  (the shape settled; the length alone settles long before the asymmetry does: at Ca 10 lx
  held within 0.2 % over t = 1.5-2 while the asymmetry grew from 0.10 to 0.21 on its way to the
  dumbbell at t ~ 3);
* ``undecided``: none of these by ``--t-max``.

Bisection on [lo, hi] (lo must end without a dumbbell by --t-max, hi with one) to a bracket
narrower than --width: the critical Ca of a dumbbell within the observation time t_max (near
the threshold the growth slows, so a longer observation finds a lower Ca, as in experiments).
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
             stretch_factor: float, seed: float = 0.0, chunk: float = 0.25, asym_dumbbell: float = 0.3,
             asym_tol: float = 0.002, steady_after: float = 4.0, window: float = 1.0) -> dict:
    """One run in steady planar extension, classified as the module docstring says; ``history``
    holds (t, lx / lx0, asymmetry) every ``chunk``."""
    v = seeded(bisolver.make_vesicle(nu=nu, level=level), seed)
    st = bisolver.Stepper(v, 1.0, bisolver.SolverSettings(remesh=True, tol=tol), Ca=Ca)
    flow = bisolver.PlanarExtension(Ca)
    lx0 = surface_lengths(v.vertices, v.faces)[0]
    history = [(0.0, 1.0, end_asymmetry(v.vertices, v.faces))]
    c0 = time.process_time()
    outcome, t = "undecided", 0.0
    try:
        while t < t_max - 1e-12:
            out = st.advance(flow, t, min(t_max, t + chunk))
            t = out.t
            ves = out.vesicle
            lx, asym = surface_lengths(ves.vertices, ves.faces)[0] / lx0, end_asymmetry(ves.vertices, ves.faces)
            history.append((t, lx, asym))
            if abs(asym) > asym_dumbbell:
                outcome = "dumbbell"
                break
            if lx > stretch_factor:
                outcome = "stretching"
                break
            back = [h for h in history if h[0] <= t - window + 1e-9]
            if back and t >= min(t_max, steady_after) and abs(lx / back[-1][1] - 1.0) < steady_tol \
                    and abs(asym - back[-1][2]) < asym_tol:
                outcome = "steady"
                break
    except bisolver.SimulationError as exc:
        outcome = "stretching" if history[-1][1] > 1.5 else f"failed ({exc.reason[:60]})"
    return {"Ca": Ca, "outcome": outcome, "t": t, "lx_ratio": history[-1][1], "asymmetry": history[-1][2],
            "history": history, "N": len(st.vesicle.vertices), "remeshes": len(st.remesh_events),
            "cpu_s": time.process_time() - c0}


def figure(runs: list[dict], nu: float, path: str) -> None:
    """The end asymmetry against t, one line per run (labelled by Ca and its outcome)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for r in runs:
        h = np.array(r["history"])
        ax.plot(h[:, 0], h[:, 2], label=f"Ca = {r['Ca']:g} ({r['outcome']})")
    ax.set_xlabel("t (mu a^3 / kappa)")
    ax.set_ylabel("end asymmetry (V+ - V-) / (V+ + V-)")
    ax.set_title(f"nu = {nu}, steady planar extension, lambda = 1")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    print(f"figure: {path}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--nu", type=float, default=0.69)
    p.add_argument("--lo", type=float, default=2.0, help="a Ca expected steady")
    p.add_argument("--hi", type=float, default=12.0, help="a Ca expected stretching")
    p.add_argument("--width", type=float, default=0.5, help="stop when hi - lo is below this")
    p.add_argument("--level", type=int, default=3)
    p.add_argument("--tol", type=float, default=1e-3)
    p.add_argument("--t-max", type=float, default=10.0, help="longest run (time units mu a^3/kappa)")
    p.add_argument("--steady-tol", type=float, default=2e-3, help="relative change of lx over the window")
    p.add_argument("--asym-tol", type=float, default=2e-3, help="change of the asymmetry over the window")
    p.add_argument("--asym-dumbbell", type=float, default=0.3, help="|asymmetry| that counts as a dumbbell")
    p.add_argument("--steady-after", type=float, default=4.0, help="earliest time a run may count as steady")
    p.add_argument("--window", type=float, default=1.0, help="time over which steady is judged")
    p.add_argument("--stretch-factor", type=float, default=2.0)
    p.add_argument("--seed", type=float, default=0.02, help="asymmetric seed eps (see seeded)")
    p.add_argument("--scan", default="", help="comma-separated Ca values: run these instead of the bisection")
    p.add_argument("--figure", default="", help="also plot the asymmetry against t of every run to this file")
    a = p.parse_args()
    print(f"## Dumbbell transition in planar extension: nu = {a.nu}, lambda = 1, level {a.level} + remeshing, "
          f"tol {a.tol}")
    print(f"{'Ca':>7} {'outcome':>12} {'t':>6} {'lx/lx0':>7} {'asymmetry':>9} {'at t=2':>7} {'at t=4':>7} {'N':>6} "
          f"{'remeshes':>8} {'cpu':>7}")
    runs = []

    def at(r: dict, t: float) -> str:
        h = [x for x in r["history"] if abs(x[0] - t) < 1e-9]
        return f"{h[0][2]:+7.3f}" if h else f"{'-':>7}"

    def show(r: dict) -> None:
        runs.append(r)
        print(f"{r['Ca']:>7.3f} {r['outcome']:>12} {r['t']:>6.2f} {r['lx_ratio']:>7.3f} {r['asymmetry']:>+9.3f} "
              f"{at(r, 2.0)} {at(r, 4.0)} {r['N']:>6} {r['remeshes']:>8} {r['cpu_s']:>6.0f}s", flush=True)

    for name in ("t_max", "steady_tol", "asym_tol", "asym_dumbbell", "window", "stretch_factor"):
        if not (np.isfinite(getattr(a, name)) and getattr(a, name) > 0):
            p.error(f"--{name.replace('_', '-')} must be a positive number, got {getattr(a, name)}")
    kw = dict(level=a.level, tol=a.tol, t_max=a.t_max, steady_tol=a.steady_tol, stretch_factor=a.stretch_factor,
              seed=a.seed, asym_tol=a.asym_tol, asym_dumbbell=a.asym_dumbbell, steady_after=a.steady_after,
              window=a.window)
    if a.scan:
        for Ca in (float(x) for x in a.scan.split(",")):
            show(run_case(a.nu, Ca, **kw))
        if a.figure:
            figure(runs, a.nu, a.figure)
        return
    lo, hi = a.lo, a.hi
    for Ca, want in ((lo, ("steady", "undecided")), (hi, ("stretching", "dumbbell"))):
        r = run_case(a.nu, Ca, **kw)
        show(r)
        if r["outcome"] not in want:
            print(f"Ca = {Ca} is {r['outcome']}, not {' or '.join(want)}: widen the bracket")
            return
    while hi - lo > a.width:
        mid = 0.5 * (lo + hi)
        r = run_case(a.nu, mid, **kw)
        show(r)
        if r["outcome"] in ("steady", "undecided"):   # no dumbbell within t_max
            lo = mid
        elif r["outcome"] in ("stretching", "dumbbell"):
            hi = mid
        else:
            print(f"Ca = {mid:.3f} {r['outcome']}: bisection stops")
            break
    print(f"critical Ca for a dumbbell within t = {a.t_max:g}: in [{lo:.3f}, {hi:.3f}] "
          f"(Kumar et al. 2020: ~5.3 at nu = 0.69)")


if __name__ == "__main__":
    main()
