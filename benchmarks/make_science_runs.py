"""Small LAOE runs behind notebooks/laoe_science.ipynb, written to data/runs/*.h5.

nu = 0.8, lambda = 1, De = 1 at level 2 (step tolerance 1e-3, the default sbdf2 scheme), three
flow cycles, one case per regime (pulsating Ca = 1 < 2 De, reorienting Ca = 3.3, symmetrical
Ca = 6 > 3.33 De) plus the symmetrical case from an oblate start. The runs shipped before
2026-12-19 were made with the semi-implicit scheme, then the default, and at the paper's
Ca = 2.6 the reorienting case ended pulsating; with today's solver Ca = 2.6 is only marginally
reorienting after three cycles (D_min = -0.026, still drifting), so the case is Ca = 3.3: inside
the paper's reorienting band 2 < Ca/De < 3.33 and below this solver's reorienting/symmetrical
line (3.73 at level 3, docs/phase_diagram_nu08.md). No run reaches its limit cycle in three
cycles (cycle-to-cycle change of D above 5e-3), and longer level-2 runs are no cheap fix: after
six cycles at Ca = 6 the change levels off near 8e-3, and at Ca = 1 the mesh degenerates (min
angle < 2 deg) at t = 7.6. Shape snapshots every 0.05 time
units (level-2 meshes, a few kB each). A finished file is kept; rerun with --force to redo.

    python benchmarks/make_science_runs.py [--force] [--only NAME ...]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import bisolver

OUT = Path(__file__).resolve().parents[1] / "data" / "runs"
CASES = {   # name: (Ca, shape); nu = 0.8, lambda = 1, De = 1
    "pulsating": (1.0, "prolate"),
    "reorienting": (3.3, "prolate"),     # 2 < Ca/De < 3.33; at 2.6 only marginally reorienting at level 2
    "symmetrical_oblate": (6.0, "oblate"),
    "symmetrical": (6.0, "prolate"),
}
NU, LAM, DE, LEVEL, TOL, CYCLES = 0.8, 1.0, 1.0, 2, 1e-3, 3.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--only", nargs="*", choices=sorted(CASES))
    args = ap.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    print(f"{'case':20s} {'Ca':>5s} {'steps':>6s} {'wall_s':>7s} {'D_min':>7s} {'D_max':>7s}")
    for name, (Ca, shape) in CASES.items():
        if args.only and name not in args.only:
            continue
        path = OUT / f"{name}.h5"
        if path.exists() and not args.force:
            print(f"{name:20s} kept {path}")
            continue
        tmp = path.with_suffix(".part.h5")
        v = bisolver.make_vesicle(nu=NU, level=LEVEL, shape=shape, relax=True)
        t0 = time.perf_counter()
        traj = bisolver.simulate(v, bisolver.LAOE(Ca=Ca, De=DE), lam=LAM, t_end=CYCLES / DE, tol=TOL,
                                 output=tmp, snapshot_every=0.05)
        tmp.replace(path)
        print(f"{name:20s} {Ca:5.2f} {len(traj):6d} {time.perf_counter() - t0:7.1f} "
              f"{traj.D.min():+7.3f} {traj.D.max():+7.3f}", flush=True)


if __name__ == "__main__":
    main()
