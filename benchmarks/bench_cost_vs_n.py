"""Step time and peak memory against the vertex count N (issue 19: cost that follows N).

Run: ``python benchmarks/bench_cost_vs_n.py [--levels 3,4] [--remeshed 0.09,0.045] [--level5] [--lam 1]``

Each case runs in its own child process, so that its peak resident memory (ru_maxrss) is its
own: a nu = 0.8 vesicle on a uniform icosphere mesh of the level given, or remeshed from level
3 with the target edge bounded by the length given (``RemeshSettings(max_edge=...)``: a
non-uniform mesh, finer where the curvature is larger), planar extension Ca = 10, lam = 1 (or ``--lam``),
sbdf2 at a fixed dt = 1e-4, S in float32 (the solver's defaults otherwise). Timed per case: the
first step, which factorises (the dense reduced system and its LU) and sets up; the median of
5 lagged steps (the LU reused, GMRES on the new shape); the next step, which refactorises
(``refactor_every = 7``: a step as it costs when it makes a fresh LU); then the ratio of the
first two to the N = 642 case of the same run. ``--level5`` adds N = 10242 (S alone 3.8 GB in float32; minutes per factorising step).
Timings on shared cores vary; the ratios are measured in one run.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time


def _child(kind: str, value: float, lam: float) -> dict:
    import numpy as np

    import bisolver
    from bisolver.surface.remesh import RemeshSettings, remesh
    from bisolver.surface.geometry import min_angle_deg

    v = bisolver.make_vesicle(0.8, level=int(value) if kind == "level" else 3)
    if kind == "remeshed":
        r = remesh(v.vertices, v.faces, RemeshSettings(max_edge=value, curvature_fraction=0.2, max_vertices=20000))
        v = bisolver.Vesicle(vertices=r.vertices, faces=r.faces)
    edges = np.linalg.norm(v.vertices[v.faces] - v.vertices[np.roll(v.faces, 1, axis=1)], axis=2)
    g = 10.0 * np.diag([1.0, -1.0, 0.0])
    st = bisolver.Stepper(v, lam, bisolver.SolverSettings(scheme="sbdf2", adaptive=False, dt_initial=1e-4,
                                                          refactor_every=7, checkpoint_every=7))
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    st.step(g, 1.0)   # Euler start: assembles, factorises
    fresh = time.perf_counter() - t0
    st.step(g, 1.0)   # first sbdf2 step
    lagged = []
    for _ in range(5):
        t0 = time.perf_counter()
        st.step(g, 1.0)
        lagged.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    st.step(g, 1.0)   # step 7: a fresh LU (refactor_every)
    refactorising = time.perf_counter() - t0
    return {"kind": kind, "value": value, "N": len(v.vertices), "edge_ratio": float(edges.max() / edges.min()),
            "min_angle": float(min_angle_deg(v.vertices, v.faces)), "fresh_s": fresh,
            "lagged_s": float(np.median(lagged)), "refactorising_s": refactorising, "peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
            "before_gb": rss0 / 2**20}


def _run_case(kind: str, value: float, lam: float, timeout: float) -> dict | None:
    cmd = [sys.executable, __file__, "--child", kind, str(value), str(lam)]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=os.environ.copy())
    except subprocess.TimeoutExpired:
        print(f"  {kind} {value}: no result within {timeout:.0f} s")
        return None
    if out.returncode != 0:
        print(f"  {kind} {value}: failed (exit {out.returncode}): {out.stderr.strip().splitlines()[-1:]}")
        return None
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--levels", default="3,4", help="uniform icosphere levels (3: N = 642, 4: 2562)")
    p.add_argument("--remeshed", default="0.09,0.05", help="largest target edges of the remeshed cases")
    p.add_argument("--level5", action="store_true", help="also N = 10242 (level 5): minutes, ~10 GB")
    p.add_argument("--lam", type=float, default=1.0, help="viscosity ratio (lam != 1: the GMRES solve)")
    p.add_argument("--timeout", type=float, default=3600.0, help="seconds per case")
    p.add_argument("--child", nargs=3, help=argparse.SUPPRESS)
    a = p.parse_args()
    if not (a.lam >= 0 and a.lam < float("inf")):
        p.error(f"--lam must be a finite number >= 0, got {a.lam}")
    if a.child:
        print(json.dumps(_child(a.child[0], float(a.child[1]), float(a.child[2]))))
        return
    cases = [("level", float(x)) for x in a.levels.split(",") if x] + \
            [("remeshed", float(x)) for x in a.remeshed.split(",") if x] + ([("level", 5.0)] if a.level5 else [])
    print(f"## Step time and peak memory against N (planar extension Ca = 10, nu = 0.8, lam = {a.lam:g}, sbdf2, "
          f"fixed dt; "
          f"load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    rows = [r for r in (_run_case(k, x, a.lam, a.timeout) for k, x in cases) if r is not None]
    base = next((r for r in rows if r["N"] == 642), None)
    print(f"{'mesh':>16} {'N':>6} {'max/min edge':>12} {'min angle':>9} {'factorising step':>16} "
          f"{'lagged step':>11} {'refactorising step':>18} {'ratio (lagged)':>14} {'ratio (factorising)':>19} "
          f"{'peak memory':>11}")
    for r in rows:
        name = f"level {int(r['value'])}" if r["kind"] == "level" else f"remeshed {r['value']:g}"
        ratio_l = f"{r['lagged_s'] / base['lagged_s']:.1f}x" if base else "-"
        ratio_f = f"{r['fresh_s'] / base['fresh_s']:.1f}x" if base else "-"
        print(f"{name:>16} {r['N']:>6} {r['edge_ratio']:>12.1f} {r['min_angle']:>8.1f}° {r['fresh_s']:>15.2f}s "
              f"{1e3 * r['lagged_s']:>9.0f}ms {1e3 * r['refactorising_s']:>16.0f}ms {ratio_l:>14} {ratio_f:>19} {r['peak_gb']:>9.2f}GB")


if __name__ == "__main__":
    main()
