"""Detect every vesicle in the real confocal fields and write overlays to check by eye.

Run:  python benchmarks/real_guv_overlays.py [--data ../shared/data/real-guv] [--out DIR] [--scale 0.75]
Reads the real images where they live (never copied into the repository), runs
stokestrap.imaging.detect.detect_field on channel 0 of each, prints a table and writes
DIR/<file>.overlay.png (default DIR: <tmp>/stokestrap-real-guv-overlays, outside the repo).
Green: in-focus vesicle contour and centre, numbered by table row; yellow: judged out of
focus; red circles: bright lipid aggregates; blue: tethers. --docs also writes the two small
PNGs of docs/imaging.md (a crop of the first overlay, and a rendered frame with its measured
contour).
"""
from __future__ import annotations

import argparse
import tempfile
import time
import warnings
from pathlib import Path

import cv2
import numpy as np

import bisolver
import stokestrap
from stokestrap.imaging.detect import detect_field
from stokestrap.imaging.overlay import field_overlay, measurement_overlay, save_png

REPO = Path(__file__).resolve().parents[1]
FILES = ["confocal-field-p1.tif", "confocal-field-p2.tif", "phase-separated-field.ome.tif"]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=REPO.parent / "shared" / "data" / "real-guv")
    ap.add_argument("--out", type=Path, default=Path(tempfile.gettempdir()) / "stokestrap-real-guv-overlays")
    ap.add_argument("--scale", type=float, default=0.75)
    ap.add_argument("--docs", action="store_true", help="also write docs/imaging/real-field-overlay.png")
    args = ap.parse_args()
    if not args.data.is_dir():
        print(f"real images not found at {args.data}; nothing to do")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"{'file':<32} {'px um':>7} {'ves':>4} {'focus':>5} {'touch':>5} {'aggr':>4} "
          f"{'tether px':>9} {'median r um':>11} {'r range um':>12} {'s':>6}")
    for name in FILES:
        path = args.data / name
        if not path.exists():
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            frames, meta = stokestrap.read_stack(path)
        t0 = time.perf_counter()
        res = detect_field(frames[0], meta.pixel_size_um)
        dt = time.perf_counter() - t0
        v = res.vesicles
        print(f"{name:<32} {meta.pixel_size_um:>7.4f} {len(v):>4} {int(v.in_focus.sum()):>5} "
              f"{int(v.touching.sum()):>5} {len(res.aggregates):>4} {int(res.tether_mask.sum()):>9} "
              f"{v.radius_um.median():>11.2f} {v.radius_um.min():>5.1f}-{v.radius_um.max():<6.1f} {dt:>6.2f}")
        ov = field_overlay(frames[0], res, scale=args.scale)
        save_png(args.out / f"{name}.overlay.png", ov)
        if args.docs and name == FILES[0]:
            full = field_overlay(frames[0], res, scale=1.0)
            crop = full[:512, :512]                       # top-left quarter at full resolution
            crop = cv2.resize(crop, (384, 384), interpolation=cv2.INTER_AREA)
            p = save_png(REPO / "docs" / "imaging" / "real-field-overlay.png", crop)
            print(f"wrote {p} ({p.stat().st_size / 1024:.0f} kB)")
    if args.docs:
        v = bisolver.make_vesicle(nu=0.9, level=4, shape="prolate", relax=False)
        cam = stokestrap.Camera(shape=(256, 256), membrane_photons_per_um2_s=1.5e5)
        vv = np.asarray(v.vertices) * 8.0 + np.array([1.5, -1.0, 0.0])
        img = stokestrap.render_frame(vv, v.faces, cam, rng=0)
        m = stokestrap.measure(img, cam.pixel_size_um)
        p = save_png(REPO / "docs" / "imaging" / "synthetic-frame.png",
                     np.hstack([cv2.cvtColor(cv2.normalize(img, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8),
                                             cv2.COLOR_GRAY2BGR),
                                measurement_overlay(img, m, cam.pixel_size_um)]))
        print(f"wrote {p} ({p.stat().st_size / 1024:.0f} kB): D {m.D:.4f}, nu {m.nu:.4f}, a {m.a_um:.3f} um "
              f"(true D {v.deformation():.4f}, nu {v.reduced_volume:.4f}, a 8.000)")
    print(f"overlays in {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
