"""What the GMRES tolerance of the lam != 1 solve (``SolverSettings.gmres_rtol``) costs and buys.

Run: ``python benchmarks/bench_gmres_rtol.py [--rtols 1e-9,1e-7,1e-6] [--lams 0.1,10] [--strong-t-end 0.3]``

Two cases per viscosity ratio, each at every tolerance, single-threaded CPU time per step:

* ``half``: half a strong LAOE cycle (nu 0.85, Ca 28.8, De 6.4, level 3, sbdf2, tol 2e-4): D and
  N1 against the first tolerance given, on its time points (linear interpolation; near a fast
  change of N1 most of a difference is the adaptive steps' times moving, also printed);
* ``Ca300``: nu 0.8, LAOE Ca 300, De 1, level 3 remeshed from the level-4 equilibrium, tol 1e-3,
  with the bound, the per-step size check and the step ceiling (the three-cycle recipe of
  docs/solver.md), to ``--strong-t-end``: steps and CPU per step (its D differs through the flip
  whatever the tolerance, so only the cost is compared).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import bisolver
from bisolver.surface.remesh import RemeshSettings


def _floats(text: str, name: str, p: argparse.ArgumentParser) -> list[float]:
    try:
        values = [float(x) for x in text.split(",") if x]
    except ValueError:
        p.error(f"--{name}: comma-separated numbers, got {text!r}")
    if not values or not all(np.isfinite(x) and x > 0 for x in values):
        p.error(f"--{name}: positive finite numbers, got {text!r}")
    return values


def half_cycle(lam: float, rtol: float):
    v = bisolver.make_vesicle(0.85, level=3, shape="prolate", relax=True)
    c0 = time.process_time()
    tr = bisolver.simulate(v, bisolver.LAOE(Ca=28.8, De=6.4), lam=lam, t_end=0.5 / 6.4,
                           settings=bisolver.SolverSettings(gmres_rtol=rtol))
    return tr, time.process_time() - c0


def strong(lam: float, rtol: float, t_end: float):
    v = bisolver.make_vesicle(nu=0.8, level=3, shape="prolate", relax=True, relax_level=4)
    settings = bisolver.SolverSettings(remesh=True, tol=1e-3, conservation_tol=1e-4, step_ceiling=0.9, gmres_rtol=rtol,
                                       remesh_options=RemeshSettings(resolution_every=1))
    c0 = time.process_time()
    tr = bisolver.simulate(v, bisolver.LAOE(Ca=300.0, De=1.0), lam=lam, t_end=t_end, settings=settings)
    return tr, time.process_time() - c0


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rtols", default="1e-9,1e-7,1e-6", help="tolerances; the first is the reference")
    p.add_argument("--lams", default="0.1,10", help="viscosity ratios (not 1: lam = 1 has no outer GMRES)")
    p.add_argument("--strong-t-end", type=float, default=0.3, help="end of the Ca 300 case (0: leave it out)")
    a = p.parse_args(argv)
    rtols, lams = _floats(a.rtols, "rtols", p), _floats(a.lams, "lams", p)
    if 1.0 in lams:
        p.error("--lams: lam = 1 solves directly (no outer GMRES); choose lam != 1")
    if not (np.isfinite(a.strong_t_end) and a.strong_t_end >= 0):
        p.error(f"--strong-t-end must be >= 0, got {a.strong_t_end}")
    print("| lam | case | gmres_rtol | steps | CPU ms per step | max \\|dD\\| | max \\|dN1\\| (max \\|N1\\|) | max \\|dt\\| of the steps |")
    print("|---|---|---|---|---|---|---|---|")
    for lam in lams:
        ref = None
        for rtol in rtols:
            tr, cpu = half_cycle(lam, rtol)
            if ref is None:
                ref, diff = tr, ("-", "-", "-")
            else:
                dD = np.abs(np.interp(ref.t, tr.t, tr.D) - ref.D).max()
                dN1 = np.abs(np.interp(ref.t, tr.t, tr.N1) - ref.N1).max()
                n = min(len(tr.t), len(ref.t))
                diff = (f"{dD:.1e}", f"{dN1:.1e} ({np.abs(ref.N1).max():.1f})", f"{np.abs(tr.t[:n] - ref.t[:n]).max():.1e}")
            print(f"| {lam:g} | half | {rtol:g} | {tr.attrs['steps']} | {1e3 * cpu / tr.attrs['steps']:.1f} | "
                  f"{' | '.join(diff)} |", flush=True)
        for rtol in rtols if a.strong_t_end > 0 else ():
            tr, cpu = strong(lam, rtol, a.strong_t_end)
            print(f"| {lam:g} | Ca300 to t = {a.strong_t_end:g} | {rtol:g} | {tr.attrs['steps']} | "
                  f"{1e3 * cpu / tr.attrs['steps']:.1f} | - | - | - |", flush=True)


if __name__ == "__main__":
    main()
