"""Wall time per simulated second of every scene in data/scenes/, with the per-component
breakdown (what each effect costs), and the ratio of each scene to the tracer scene.

    python benchmarks/bench_scenes.py [--scenes data/scenes/*.toml] [--cycles N] [--radius-um A]

Ratios are measured in one run; absolute times depend on the machine's load.
"""
from __future__ import annotations

import argparse
import glob
import time
from pathlib import Path

import stokestrap

ROOT = Path(__file__).resolve().parents[1]
COMPONENTS = ("setup", "shape", "render", "measure", "controller", "loop_and_device")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=sorted(glob.glob(str(ROOT / "data" / "scenes" / "*.toml"))))
    ap.add_argument("--cycles", type=float, default=None, help="override the scenes' LAOE cycles")
    ap.add_argument("--radius-um", type=float, default=None, help="override the scenes' vesicle radius (um)")
    args = ap.parse_args()
    rows = []
    for path in args.scenes:
        d = stokestrap.Scene.from_toml(path).to_dict()
        if args.cycles is not None:
            d["protocol"]["cycles"] = args.cycles
        if args.radius_um is not None:
            d["vesicle"]["radius_um"] = args.radius_um
        scene = stokestrap.Scene.from_dict(d)
        t0 = time.perf_counter()
        res = stokestrap.run_experiment(scene)
        wall = time.perf_counter() - t0
        per = {k: res.timings_s.get(k, 0.0) / scene.duration_s for k in COMPONENTS}
        rows.append((scene.name, scene.vesicle.model, scene.imaging.mode, scene.duration_s, wall, per,
                     res.metrics["trapped"], res.metrics.get("D_rms_error")))
    tracer = next((r for r in rows if r[1] == "tracer"), None)
    head = (f"{'scene':28s} {'model':16s} {'imaging':9s} {'sim s':>6s} {'wall s':>7s} {'wall/sim':>8s} "
            f"{'x tracer':>8s} " + " ".join(f"{c[:10]:>10s}" for c in COMPONENTS) + "  trapped  D_rms")
    print(head)
    print("-" * len(head))
    for name, model, img, sim, wall, per, trapped, drms in rows:
        ratio = (wall / sim) / (tracer[4] / tracer[3]) if tracer else float("nan")
        comp = " ".join(f"{per[c]:10.4f}" for c in COMPONENTS)
        print(f"{name:28s} {model:16s} {img:9s} {sim:6.1f} {wall:7.2f} {wall / sim:8.3f} {ratio:8.1f} {comp}  "
              f"{str(trapped):7s}  {drms if drms == drms else float('nan'):.4f}")
    print("\ncomponent columns: wall seconds per simulated second; wall/sim < 1 is faster than real time")


if __name__ == "__main__":
    main()
