"""Imaging speed on one core: frames/s of render_frame and measure at 256x256 and 512x512.

Run:  python benchmarks/bench_imaging.py [--repeat N] [--accuracy]
One thread everywhere (BLAS, OpenCV, numba); a level-3 (642-vertex) and a level-4 mesh of a
prolate vesicle of 10 um radius; the default Camera (widefield) with its noise model. Targets
of issue 6: render_frame >= 200 frames/s and measure >= 500 frames/s at 512x512. "tracked":
measure with previous= the last frame's Measurement (the closed loop's and analyze_stack's case).
--accuracy adds a table of measure's errors on rendered prolate spheroids (known D, centroid,
nu, a analytically) over dye brightness (ring SNR), in-plane angle, position and focal offset.
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse   # noqa: E402
import time       # noqa: E402
from dataclasses import replace   # noqa: E402

import cv2        # noqa: E402
import numpy as np   # noqa: E402

import bisolver    # noqa: E402
import stokestrap  # noqa: E402


def timeit(fn, repeat: int) -> float:
    """Median CPU seconds per call over ``repeat`` calls (after two warm-up calls).

    CPU time of this process (time.process_time, one thread), so that time spent waiting
    for the core on a shared machine is not counted; the wall time is reported beside it.
    """
    fn()
    fn()
    ts, wall = [], []
    for _ in range(repeat):
        w0, t0 = time.perf_counter(), time.process_time()
        fn()
        ts.append(time.process_time() - t0)
        wall.append(time.perf_counter() - w0)
    WALL.append(float(np.median(wall)))
    return float(np.median(ts))


WALL: list[float] = []


def accuracy_table(n_seeds: int = 4) -> None:
    """Max |error| of measure over seeds, angles (0, 30, 90 deg) and positions, per condition."""
    import math

    from stokestrap.imaging.axisymmetric import spheroid_area_volume

    v, f = bisolver.icosphere(4)
    v = np.asarray(v)
    A, B = 12.0, 9.0
    area, vol = spheroid_area_volume(A, B)
    a_true = math.sqrt(area / (4 * math.pi))
    nu_true = 3 * vol / (4 * math.pi * a_true ** 3)
    print("\nmeasure errors on rendered (12, 9, 9) um prolate spheroids, max over "
          f"{n_seeds} noise seeds x 3 angles x 2 positions")
    print(f"{'camera':<24} {'focus um':>8} {'ring SNR':>8} {'|dD|':>8} {'|dx| um':>8} {'|dnu|':>8} "
          f"{'|da|/a %':>8} {'sigma_D':>8} {'ok':>5}")
    base = stokestrap.Camera()
    for label, cam in [("widefield x1", base),
                       ("widefield x0.1", replace(base, membrane_photons_per_um2_s=1.5e5)),
                       ("widefield x0.033", replace(base, membrane_photons_per_um2_s=5e4)),
                       ("widefield x0.017", replace(base, membrane_photons_per_um2_s=2.5e4)),
                       ("confocal x0.1", replace(base, sectioning="confocal", membrane_photons_per_um2_s=1.5e5)),
                       ("airy PSF x0.1", replace(base, psf="airy", membrane_photons_per_um2_s=1.5e5))]:
        for dz in (0.0, 2.0):
            err = dict(D=0.0, x=0.0, nu=0.0, a=0.0)
            snr, sig, ok = [], [], True
            s_sec = math.sqrt(1 - dz * dz / (B * B))
            for ang in (0.0, math.radians(30), math.radians(90)):
                c, sn = math.cos(ang), math.sin(ang)
                R = np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1.0]])
                lx = 2 * math.hypot(A * c, B * sn)
                ly = 2 * math.hypot(A * sn, B * c)
                for pos in ((0.0, 0.0), (7.3, -5.1)):
                    vv = (v * np.array([A, B, B])) @ R.T + np.array([pos[0], pos[1], 0.0])
                    for seed in range(n_seeds):
                        img = stokestrap.render_frame(vv, f, cam, rng=seed, focal_z_um=dz)
                        m = stokestrap.measure(img, cam.pixel_size_um)
                        ok &= m.ok
                        err["D"] = max(err["D"], abs(m.D - (lx - ly) / (lx + ly)))
                        err["x"] = max(err["x"], math.hypot(m.x_um - pos[0], m.y_um - pos[1]))
                        err["nu"] = max(err["nu"], abs(m.nu - nu_true))
                        err["a"] = max(err["a"], abs(m.a_um / (a_true * s_sec) - 1))
                        snr.append(m.snr)
                        sig.append(m.sigma_D)
            print(f"{label:<24} {dz:>8.1f} {np.median(snr):>8.0f} {err['D']:>8.5f} {err['x']:>8.4f} "
                  f"{err['nu']:>8.5f} {100 * err['a']:>8.3f} {np.median(sig):>8.5f} {str(ok):>5}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200)
    ap.add_argument("--accuracy", action="store_true", help="also print the accuracy table")
    args = ap.parse_args()
    cv2.setNumThreads(1)
    rows = []
    for size in (256, 512):
        for level in (3, 4):
            v = bisolver.make_vesicle(nu=0.9, level=level, shape="prolate", relax=False)
            vv = np.asarray(v.vertices) * 10.0 * (0.6 if size == 256 else 1.0)   # fits the field
            cam = stokestrap.Camera(shape=(size, size))
            rng = np.random.default_rng(0)
            t_r = timeit(lambda: stokestrap.render_frame(vv, v.faces, cam, rng=rng), args.repeat)
            cam_nn = replace(cam, noise="none")
            t_rn = timeit(lambda: stokestrap.render_frame(vv, v.faces, cam_nn), args.repeat)
            frame = stokestrap.render_frame(vv, v.faces, cam, rng=1)
            t_m = timeit(lambda: stokestrap.measure(frame, cam.pixel_size_um), args.repeat)
            m = stokestrap.measure(frame, cam.pixel_size_um)
            t_t = timeit(lambda: stokestrap.measure(frame, cam.pixel_size_um, previous=m), args.repeat)
            rows.append((size, level, len(v.vertices), t_r, t_rn, t_m, m.ok, WALL[-4], WALL[-2], t_t))
    print("CPU time per frame (one thread); wall-clock medians in the last two columns")
    print(f"{'frame':>9} {'mesh':>10} {'render ms':>10} {'render/s':>9} {'(no noise)/s':>12} "
          f"{'measure ms':>11} {'measure/s':>10} {'tracked/s':>10} {'ok':>4} {'wall render ms':>15} {'wall measure ms':>16}")
    for size, level, nv, t_r, t_rn, t_m, ok, w_r, w_m, t_t in rows:
        print(f"{size:>4}x{size:<4} L{level} {nv:>6}v {1e3 * t_r:>10.2f} {1 / t_r:>9.0f} {1 / t_rn:>12.0f} "
              f"{1e3 * t_m:>11.2f} {1 / t_m:>10.0f} {1 / t_t:>10.0f} {str(ok):>4} {1e3 * w_r:>15.2f} {1e3 * w_m:>16.2f}")
    r512 = [r for r in rows if r[0] == 512 and r[1] == 3][0]
    print(f"512x512, level 3: render {1 / r512[3]:.0f} frames/s (target 200), "
          f"measure {1 / r512[5]:.0f} frames/s cold, {1 / r512[9]:.0f} tracked (target 500); "
          f"cold/tracked time ratio {r512[5] / r512[9]:.2f}")
    if args.accuracy:
        accuracy_table()


if __name__ == "__main__":
    main()
