"""What the per-step conservation bound (``SolverSettings.conservation_tol``) costs and buys.

Run: ``python benchmarks/conservation_bound.py [--cases half,ten,ca300]``

Each case runs twice, without the bound (conservation_tol = None, the default) and with
1e-4, and prints the steps, rejected steps, the largest per-step area or volume
change before the projection (``Trajectory.step_area_change`` / ``step_volume_change``), how
many steps exceed 1e-4, the D range and the CPU seconds:

* ``half``: nu 0.85, LAOE Ca 28.8, De 6.4, level 3, half a cycle, semi-implicit Euler;
* ``ten``: the same flow over 10 cycles with sbdf2 (the no-regression run of issue 19);
* ``ca300``: nu 0.8, LAOE Ca 300, De 1, level 3 remeshed, tol 1e-3, to t = 0.25.

About 5 minutes single-threaded (docs/solver.md, "Conservation bound").
"""
from __future__ import annotations

import argparse
import time

import numpy as np

import bisolver

CASES = {
    "half": dict(nu=0.85, flow=(28.8, 6.4), t_end=0.5 / 6.4, settings=dict(scheme="semi-implicit")),
    "ten": dict(nu=0.85, flow=(28.8, 6.4), t_end=10 / 6.4, settings=dict()),
    "ca300": dict(nu=0.8, flow=(300.0, 1.0), t_end=0.25, settings=dict(remesh=True, tol=1e-3)),
}


def run(case: dict, conservation_tol: float | None) -> dict:
    v = bisolver.make_vesicle(nu=case["nu"], level=3, shape="prolate", relax=True)
    Ca, De = case["flow"]
    settings = bisolver.SolverSettings(conservation_tol=conservation_tol, **case["settings"])
    c0 = time.process_time()
    tr = bisolver.simulate(v, bisolver.LAOE(Ca=Ca, De=De), t_end=case["t_end"], settings=settings)
    cpu = time.process_time() - c0
    change = np.maximum(np.abs(tr.step_area_change), np.abs(tr.step_volume_change))
    change = change[np.isfinite(change)]
    return dict(steps=tr.attrs["steps"], rejected=tr.attrs["rejected_steps"], largest=change.max(),
                above=int((change > 1e-4).sum()), D=(tr.D.min(), tr.D.max()), cpu=cpu)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="half,ten,ca300", help="comma-separated: " + ", ".join(CASES))
    a = p.parse_args(argv)
    names = [c for c in a.cases.split(",") if c]
    for c in names:
        if c not in CASES:
            p.error(f"--cases: unknown case {c!r}; choose from {', '.join(CASES)}")
    print("| case | conservation_tol | steps | rejected | largest change | steps above 1e-4 | D range | CPU s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in names:
        for ctol in (None, 1e-4):
            r = run(CASES[name], ctol)
            print(f"| {name} | {ctol} | {r['steps']} | {r['rejected']} | {r['largest']:.2e} | {r['above']} | "
                  f"[{r['D'][0]:+.4f}, {r['D'][1]:+.4f}] | {r['cpu']:.0f} |", flush=True)


if __name__ == "__main__":
    main()
