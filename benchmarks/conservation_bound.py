"""What the per-step conservation bound (``SolverSettings.conservation_tol``) costs and buys.

Run: ``python benchmarks/conservation_bound.py [--cases half,ten,ca300] [--variants none,bound] [--t-end T]
[--max-vertices N] [--min-edge L]``

Each case runs in each variant: ``none`` (the defaults), ``bound`` (conservation_tol = 1e-4),
``combined`` (the bound and, for remeshed cases, the size field checked every step,
``RemeshSettings(resolution_every=1)``), ``ceiling`` (combined, and the step ceiling
``step_ceiling = 0.9``), ``guard`` (ceiling, and for remeshed cases the angle guard
``RemeshSettings(step_angle_guard_deg=15)``) and ``drop`` (guard, and the order drop
``order_drop_after = 2``); ``recipe`` is ``SolverSettings.strong_flow()`` (the drop variant with
``min_edge`` 0.04 and ``max_vertices`` 1500; ``bisolver run --strong-flow``). ``--max-vertices`` caps the remesher and ``--min-edge`` sets its smallest
target edge (defaults: ``RemeshSettings``').
Printed: the steps, rejected steps (and their
causes: error estimate, mesh, conservation bound), the largest per-step area or volume change
before the projection (``Trajectory.step_area_change`` / ``step_volume_change``), how many steps
exceed 1e-4, the D range, the smallest triangle angle (deg), the remeshes (and, after a slash,
those dropped as futile) and the CPU seconds.
Cases:

* ``half``: nu 0.85, LAOE Ca 28.8, De 6.4, level 3, half a cycle, semi-implicit Euler;
* ``ten``: the same flow over 10 cycles with sbdf2 (the no-regression run of issue 19);
* ``ca300``: nu 0.8, LAOE Ca 300, De 1, level 3 remeshed, tol 1e-3, to t = 0.25;
* ``ca300x3``: the same over three cycles, from the level-4 equilibrium;
* ``ca1000``: nu 0.8, LAOE Ca 1000, De 1, three cycles, level 3 remeshed from the level-4
  equilibrium, tol 1e-3 (issue 19's hardest case, as ``bisolver run --remesh``; 52 CPU min in
  the ``combined`` variant);
* ``lam0.1``, ``lam10``: nu 0.8, LAOE Ca 300, De 1, three cycles, viscosity ratio 0.1 or 10, level 3
  remeshed from the level-4 equilibrium, tol 1e-3;
* ``tube4.7``, ``tube8.9``, ``tube17.7``: nu 0.64, LAOE Ca 21.3, three cycles, level 3 remeshed
  from the level-4 equilibrium (the paper's tubular runs, as ``bisolver run --remesh``).

The default cases and variants take about 5 minutes single-threaded; the three tubes in the
``combined`` variant about 6 (docs/solver.md, "Conservation bound").
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

import bisolver
from bisolver.dynamics.step_loop import REJECTION_CAUSES
from bisolver.surface.remesh import RemeshSettings

CASES = {
    "half": dict(nu=0.85, flow=(28.8, 6.4), t_end=0.5 / 6.4, settings=dict(scheme="semi-implicit")),
    "ten": dict(nu=0.85, flow=(28.8, 6.4), t_end=10 / 6.4, settings=dict()),
    "ca300": dict(nu=0.8, flow=(300.0, 1.0), t_end=0.25, settings=dict(remesh=True, tol=1e-3)),
    "ca300x3": dict(nu=0.8, flow=(300.0, 1.0), t_end=3.0, settings=dict(remesh=True, tol=1e-3), relax_level=4),
    "ca1000": dict(nu=0.8, flow=(1000.0, 1.0), t_end=3.0, settings=dict(remesh=True, tol=1e-3), relax_level=4),
    **{f"lam{lam:g}": dict(nu=0.8, flow=(300.0, 1.0), t_end=3.0, settings=dict(remesh=True, tol=1e-3), relax_level=4,
                           lam=lam) for lam in (0.1, 10.0)},
    **{f"tube{De:g}": dict(nu=0.64, flow=(21.3, De), t_end=3 / De, settings=dict(remesh=True), relax_level=4)
       for De in (4.7, 8.9, 17.7)},
}
VARIANTS = ("none", "bound", "combined", "ceiling", "guard", "drop", "recipe")


def run(case: dict, variant: str, t_end: float | None = None, max_vertices: int | None = None,
        min_edge: float | None = None) -> dict:
    """One case in one variant (``t_end``: instead of the case's own end time; ``max_vertices``: the
    remesher's cap; ``min_edge``: its smallest target edge)."""
    v = bisolver.make_vesicle(nu=case["nu"], level=3, shape="prolate", relax=True,
                              relax_level=case.get("relax_level"))
    Ca, De = case["flow"]
    if variant == "recipe":
        settings = bisolver.SolverSettings.strong_flow()
        remesh = {k: val for k, val in (("max_vertices", max_vertices), ("min_edge", min_edge)) if val}
        settings.remesh_options = dataclasses.replace(settings.remesh_options, **remesh)
        return _measured(v, case, Ca, De, t_end, settings)
    extra = {}
    if variant != "none":
        extra["conservation_tol"] = 1e-4
    if case["settings"].get("remesh"):
        remesh = {"max_vertices": max_vertices} if max_vertices else {}
        if min_edge:
            remesh["min_edge"] = min_edge
        if variant in ("combined", "ceiling", "guard", "drop"):
            remesh["resolution_every"] = 1
        if variant in ("guard", "drop"):
            remesh["step_angle_guard_deg"] = 15.0
        if remesh:
            extra["remesh_options"] = RemeshSettings(**remesh)
    if variant in ("ceiling", "guard", "drop"):
        extra["step_ceiling"] = 0.9
    if variant == "drop":
        extra["order_drop_after"] = 2
    settings = bisolver.SolverSettings(**case["settings"], **extra)
    return _measured(v, case, Ca, De, t_end, settings)


def _measured(v, case: dict, Ca: float, De: float, t_end: float | None, settings) -> dict:
    """Run ``v`` in the case's flow with ``settings``; what the table prints."""
    c0 = time.process_time()
    tr = bisolver.simulate(v, bisolver.LAOE(Ca=Ca, De=De), lam=case.get("lam", 1.0), t_end=t_end or case["t_end"],
                           settings=settings)
    cpu = time.process_time() - c0
    change = np.maximum(np.abs(tr.step_area_change), np.abs(tr.step_volume_change))
    change = change[np.isfinite(change)]
    causes = "/".join(str(tr.attrs[f"rejected_{c}_steps"]) for c in REJECTION_CAUSES)
    return dict(steps=tr.attrs["steps"], rejected=tr.attrs["rejected_steps"], causes=causes, largest=change.max(),
                min_angle=tr.attrs["min_angle_deg"], remeshes=len(tr.remesh), futile=tr.attrs.get("futile_remeshes", 0),
                above=int((change > 1e-4).sum()), D=(tr.D.min(), tr.D.max()), cpu=cpu)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default="half,ten,ca300", help="comma-separated: " + ", ".join(CASES))
    p.add_argument("--variants", default="none,bound", help="comma-separated: " + ", ".join(VARIANTS))
    p.add_argument("--t-end", type=float, default=None, help="end every case at this time (default: its own)")
    p.add_argument("--max-vertices", type=int, default=None, help="the remesher's vertex cap (default: RemeshSettings')")
    p.add_argument("--min-edge", type=float, default=None,
                   help="the remesher's smallest target edge (default: RemeshSettings')")
    a = p.parse_args(argv)
    if a.t_end is not None and not a.t_end > 0:
        p.error(f"--t-end must be > 0, got {a.t_end}")
    if a.max_vertices is not None and a.max_vertices < 12:
        p.error(f"--max-vertices must be >= 12, got {a.max_vertices}")
    if a.min_edge is not None and not a.min_edge > 0:
        p.error(f"--min-edge must be > 0, got {a.min_edge}")
    names = [c for c in a.cases.split(",") if c]
    variants = [c for c in a.variants.split(",") if c]
    for c in names:
        if c not in CASES:
            p.error(f"--cases: unknown case {c!r}; choose from {', '.join(CASES)}")
    for c in variants:
        if c not in VARIANTS:
            p.error(f"--variants: unknown variant {c!r}; choose from {', '.join(VARIANTS)}")
    print("| case | variant | steps | rejected (error/mesh/conservation) | largest change | steps above 1e-4 | "
          "D range | min angle | remeshes/futile | CPU s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in names:
        for variant in variants:
            r = run(CASES[name], variant, a.t_end, a.max_vertices, a.min_edge)
            print(f"| {name} | {variant} | {r['steps']} | {r['rejected']} ({r['causes']}) | {r['largest']:.2e} | "
                  f"{r['above']} | "
                  f"[{r['D'][0]:+.4f}, {r['D'][1]:+.4f}] | {r['min_angle']:.1f} | "
                  f"{r['remeshes']}/{r['futile']} | {r['cpu']:.0f} |",
                  flush=True)


if __name__ == "__main__":
    main()
