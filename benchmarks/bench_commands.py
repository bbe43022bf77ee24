"""Wall time of each command the README lists, as a user would run it (README, "What you can
run"): every command in a fresh process in a temporary folder, in the order the README gives.

Runs that would take hours are measured on a part and scaled, as the table says: ``bisolver
run`` on 1 of its 10 cycles, ``bisolver sweep`` on one of its 64 points (plus the whole grid
with the quasi-spherical model). Prints a Markdown table (seconds).

    python benchmarks/bench_commands.py [--skip-accuracy]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real-guv" / "confocal-field-p1.tif"


def _stack(path: Path, n: int = 50) -> None:
    """A synthetic 256x256 stack of n frames of a prolate vesicle turning in the image plane."""
    code = f"""
import numpy as np, tifffile, bisolver, stokestrap
v = bisolver.make_vesicle(nu=0.9, level=3, shape='prolate', relax=False)
cam = stokestrap.Camera(shape=(256, 256), pixel_size_um=0.16)
rng = np.random.default_rng(0)
frames = []
for a in np.linspace(0, np.pi / 2, {n}):
    R = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    frames.append(stokestrap.render_frame(v.vertices @ R.T * 6.0, v.faces, cam, focal_z_um=0.0, rng=rng))
tifffile.imwrite({str(path)!r}, np.array(frames), imagej=True, resolution=(1 / 0.16, 1 / 0.16),
                 metadata={{'unit': 'um', 'axes': 'TYX'}})
"""
    subprocess.run([sys.executable, "-c", code], check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--skip-accuracy", action="store_true", help="leave out bisolver accuracy (the longest)")
    args = ap.parse_args()
    bindir = Path(sys.executable).parent
    env = dict(os.environ, MPLBACKEND="Agg")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        _stack(work / "stack.tif")
        runs = [
            ("stokestrap demo", ["stokestrap", "demo", "--no-progress"], 1),
            ("stokestrap experiment data/scenes/bi_imaging_mpc.toml --out exp.h5",
             ["stokestrap", "experiment", str(REPO / "data/scenes/bi_imaging_mpc.toml"), "--out", "exp.h5",
              "--no-progress"], 1),
            ("stokestrap trap --period 2 --eps0 2.5 --controller mpc",
             ["stokestrap", "trap", "--period", "2", "--eps0", "2.5", "--controller", "mpc", "--no-progress"], 1),
            ("stokestrap tune data/tune/default.toml --out tuning.csv",
             ["stokestrap", "tune", str(REPO / "data/tune/default.toml"), "--out", "tuning.csv", "--no-progress"], 1),
            ("stokestrap analyze stack.tif --out table.csv (50 frames, 256x256)",
             ["stokestrap", "analyze", "stack.tif", "--out", "table.csv", "--no-progress"], 1),
        ]
        if REAL.exists():
            runs.append(("stokestrap analyze confocal-field-p1.tif --out field.csv (1024x1024 field)",
                         ["stokestrap", "analyze", str(REAL), "--out", "field.csv", "--no-progress"], 1))
        runs += [
            ("bisolver shape --nu 0.8 --out vesicle.vtk", ["bisolver", "shape", "--nu", "0.8", "--out", "vesicle.vtk",
                                                            "--no-progress"], 1),
            ("bisolver run --nu 0.85 --ca 28.8 --de 6.4 --lam 1 --cycles 10 --level 3 --out run.h5 (1 cycle x 10)",
             ["bisolver", "run", "--nu", "0.85", "--ca", "28.8", "--de", "6.4", "--lam", "1", "--cycles", "1",
              "--level", "3", "--out", "run.h5", "--no-progress"], 10),
            ("bisolver plot run.h5 --out run.png --snapshots snaps.png",
             ["bisolver", "plot", "run.h5", "--out", "run.png", "--snapshots", "snaps.png"], 1),
            ("bisolver export run.h5 --out run.xdmf", ["bisolver", "export", "run.h5", "--out", "run.xdmf",
                                                       "--no-progress"], 1),
            ("bisolver sweep --nu 0.8 --ca 2:40:8 --de 1:10:8 --out phase.csv (1 BI point x 64)",
             ["bisolver", "sweep", "--nu", "0.8", "--ca", "10", "--de", "4", "--out", "point.csv", "--workers", "1",
              "--no-progress"], 64),
            ("bisolver sweep --nu 0.8 --ca 2:40:8 --de 1:10:8 --model qs --out qs.csv",
             ["bisolver", "sweep", "--nu", "0.8", "--ca", "2:40:8", "--de", "1:10:8", "--model", "qs", "--out", "qs.csv",
              "--no-progress"], 1),
        ]
        if not args.skip_accuracy:
            runs.append(("bisolver accuracy", ["bisolver", "accuracy", "--no-progress"], 1))
        for label, argv, scale in runs:
            t0 = time.perf_counter()
            out = subprocess.run([str(bindir / argv[0])] + argv[1:], cwd=work, env=env, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            status = "ok" if out.returncode in (0, 1) else f"exit {out.returncode}: {out.stderr.strip()[-200:]}"
            rows.append((label, wall, scale, status))
            print(f"{label}: {wall:.1f} s x {scale} ({status})", file=sys.stderr, flush=True)
    load = os.getloadavg()[0]
    print(f"\n| command | wall s | estimate |\n| --- | --- | --- |")
    for label, wall, scale, status in rows:
        est = f"{wall * scale:.0f} s" if scale == 1 else f"{wall * scale / 60:.0f} min ({wall:.0f} s x {scale})"
        print(f"| `{label}` | {wall:.1f} | {est} {'' if status == 'ok' else status} |")
    print(f"\nload average at the end: {load:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
