"""Does a level-3 limit cycle survive on a finer mesh? Level 3 to its limit cycle, then level 4.

Runs nu = 0.8, lambda = 1 in LAOE(Ca, De) for ``--cycles3`` periods at level 3, refines the
final shape with ``bisolver.refine_vesicle`` (new vertices on the fitted surface) and runs
``--cycles4`` more periods at level 4, and the same periods at level 3 from the same shape
for comparison. Prints per cycle the signed asymmetry |D_max| - |D_min| (the paper's
reorienting/symmetrical rule compares its magnitude with 0.01) and the wall times. Starting
level 4 on the level-3 limit cycle skips the transient cycles that dominate a cold start.

    python benchmarks/limit_cycle_refined.py --ca 3.7 [--de 1] [--cycles3 10] [--cycles4 5] [--tol 2e-4]
        [--start level3_vertices.npy] [--scheme semi-implicit --ridge 1e-3]
        [--settle-blocks 4 --save-dir DIR]

--start skips the level-3 run from rest (vertices of a level-3 shape on the limit cycle, at a
whole period); --scheme/--ridge set the scheme and curvature-fit ridge of both continued runs
(the default sbdf2 with plain fits collapses at level 4 near a flow reversal at De = 1:
docs/solver.md). --settle-blocks B runs each continued run as ``bisolver.settle_limit_cycle``
(blocks of --cycles4 periods, at most B, slowest mode extrapolated) and prints its blocks;
--save-dir keeps every block's final vertices (``<stage>_block<k>.npy``) so that a killed
level-4 run can be continued with --start-fine.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

import bisolver
from bisolver.surface import geometry as geo
from bisolver.analysis.settle import cycle_extremes, settle_limit_cycle
from bisolver import SolverSettings


def signed_asymmetry(traj, De: float, n: int) -> list[float]:
    """|D_max| - |D_min| of each of the first n whole periods of ``traj``."""
    ext = cycle_extremes(np.asarray(traj.t), np.asarray(traj.D), 1.0 / De)[:n]
    return [round(abs(float(hi)) - abs(float(lo)), 4) for hi, lo in ext]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ca", type=float, required=True)
    ap.add_argument("--de", type=float, default=1.0)
    ap.add_argument("--nu", type=float, default=0.8)
    ap.add_argument("--cycles3", type=int, default=10)
    ap.add_argument("--cycles4", type=int, default=5)
    ap.add_argument("--tol", type=float, default=2e-4)
    ap.add_argument("--progress", action="store_true")
    ap.add_argument("--start", help="level-3 vertices (.npy) on the limit cycle: skip the run from rest")
    ap.add_argument("--scheme", default="sbdf2", choices=["sbdf2", "semi-implicit"], help="of the continued runs")
    ap.add_argument("--ridge", type=float, default=0.0, help="fit_ridge of the continued runs")
    ap.add_argument("--fine-only", action="store_true", help="skip the level-3 continued run")
    ap.add_argument("--settle-blocks", type=int, default=0,
                    help="settle each continued run in blocks of --cycles4 periods, at most this many (0: one run)")
    ap.add_argument("--save-dir", help="write each block's final vertices here (.npy)")
    ap.add_argument("--start-fine", help="level-4 vertices (.npy) to continue from instead of refining --start")
    a = ap.parse_args()
    if a.settle_blocks == 1 or a.settle_blocks < 0:
        ap.error(f"--settle-blocks must be 0 or >= 2 (settling is judged block to block), got {a.settle_blocks}")
    if a.start_fine and not (a.fine_only and a.start):
        ap.error("--start-fine continues a level-4 run: give --fine-only and the level-3 --start it was refined from "
                 "(else a level-3 run from rest would come first)")
    flow = bisolver.LAOE(Ca=a.ca, De=a.de)

    def run(ves, cycles, settings=None):
        t0 = time.perf_counter()
        traj = bisolver.simulate(ves, flow, lam=1.0, t_end=cycles / a.de, tol=a.tol, progress=a.progress,
                                 settings=settings)
        return traj, time.perf_counter() - t0

    coarse = bisolver.make_vesicle(nu=a.nu, level=3, relax=True)
    if a.start:
        settled = bisolver.Vesicle(np.load(a.start), coarse.faces)
    else:
        tr3, w3 = run(coarse, a.cycles3)
        print(json.dumps({"stage": "level 3 from rest", "wall_s": round(w3), "steps": len(tr3.t),
                          "asymmetry": signed_asymmetry(tr3, a.de, a.cycles3)}), flush=True)
        settled = bisolver.Vesicle(tr3.final_vertices, coarse.faces)
    fine = bisolver.refine_vesicle(settled)
    if a.start_fine:
        fine = bisolver.Vesicle(np.load(a.start_fine), fine.faces)
    print(json.dumps({"stage": "level-4 start (--start-fine)" if a.start_fine else "refined", "vertices": len(fine.vertices), "min_angle_deg": round(fine.min_angle_deg(), 1),
                      "nu": round(geo.reduced_volume(fine.area, fine.volume), 5)}), flush=True)
    settings = SolverSettings(scheme=a.scheme, fit_ridge=a.ridge)
    continued = [("level 4 continued", fine)] if a.fine_only else [("level 3 continued", settled), ("level 4 continued", fine)]
    for name, ves in continued:
        if a.settle_blocks:
            run_settled(name, ves, settings, a)
            continue
        tr, w = run(ves, a.cycles4, settings)
        print(json.dumps({"stage": name, "wall_s": round(w), "steps": len(tr.t), "min_angle_deg": round(tr.attrs["min_angle_deg"], 1),
                          "asymmetry": signed_asymmetry(tr, a.de, a.cycles4)}), flush=True)


def run_settled(name: str, ves: "bisolver.Vesicle", settings: SolverSettings, a: argparse.Namespace) -> None:
    """One continued run as settle blocks; prints each block and the settled asymmetry."""
    from pathlib import Path

    stage = name.replace(" ", "_")
    out = Path(a.save_dir) if a.save_dir else None
    if out:
        out.mkdir(parents=True, exist_ok=True)

    def on_block(k, traj):
        if out:
            np.save(out / f"{stage}_block{k}.npy", traj.final_vertices)
        print(json.dumps({"stage": name, "block": k, "steps": len(traj.t),
                          "asymmetry": signed_asymmetry(traj, a.de, a.cycles4)}), flush=True)

    t0 = time.perf_counter()
    rep = settle_limit_cycle(ves, bisolver.LAOE(Ca=a.ca, De=a.de), block_cycles=a.cycles4, max_blocks=a.settle_blocks,
                             tol=a.tol, settings=settings, log=lambda m: print(f"{name}: {m}", flush=True),
                             on_block=on_block)
    if out:
        np.save(out / f"{stage}_settled.npy", rep.state)
    print(json.dumps({"stage": name, "settled": rep.settled, "cycles": rep.cycles, "wall_s": round(time.perf_counter() - t0),
                      "asymmetry": round(rep.blocks[-1]["asymmetry"], 5), "D_max": round(rep.blocks[-1]["D_max"], 5),
                      "D_min": round(rep.blocks[-1]["D_min"], 5)}), flush=True)


if __name__ == "__main__":
    main()
