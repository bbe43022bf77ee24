"""Flicker spectroscopy on the twin: kappa recovered from synthetic stacks, accuracy against cost.

Run:  python benchmarks/flicker_accuracy.py [--repeats 8] [--frames 50,100,200,400,800] [--quick]
One thread everywhere. A fluctuating vesicle (kappa = 22.3 kBT, outer viscosity 0.030 Pa s,
295.15 K) is rendered by a confocal stokestrap.Camera (0.16 um pixels, default photons and
noise) into ``synthetic_flicker_stack`` frames 2 s apart, and stokestrap.flicker fits kappa
and sigma_bar with the camera's section and PSF widths. Table 1: one stack per seed at
R = 8 um, sigma_bar = 50, exposure 10 ms, fitted on its first N frames: mean and spread of
kappa over the seeds, the mean stated error, the fraction of seeds whose kappa is within its
stated error (68 % expected), the same for sigma_bar, and the CPU seconds per frame to render
and to analyse. Table 2: 200 frames over vesicle size, exposure and photon budget, and with
the exposure, section and blur left out of the fit (what each correction is worth).
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse   # noqa: E402
import time       # noqa: E402

import numpy as np   # noqa: E402

import stokestrap    # noqa: E402

KAPPA = 22.3


def stack(n, seed, radius_um=8.0, exposure_ms=10.0, photons=1.5e6, sigma_bar=50.0):
    side = int(2.4 * radius_um / 0.16) + 24
    cam = stokestrap.Camera(shape=(side, side), sectioning="confocal", membrane_photons_per_um2_s=photons)
    t0 = time.process_time()
    frames, truth = stokestrap.synthetic_flicker_stack(n, radius_um=radius_um, exposure_ms=exposure_ms,
                                                       sigma_bar=sigma_bar, camera=cam, seed=seed)
    return frames, truth, (time.process_time() - t0) / n


def fit(frames, truth, exposure=True, section=True, blur=True):
    t0 = time.process_time()
    r = stokestrap.flicker(frames, 0.16, truth.exposure_ms if exposure else 0.0, truth.temperature_K,
                           section_sigma_um=truth.section_sigma_um if section else 0.0,
                           psf_sigma_um=truth.psf_sigma_um if blur else 0.0)
    return r, (time.process_time() - t0) / len(frames)


def row(label, results, sigma_true, gen_s, fit_s):
    k = np.array([r.kappa_kT for r in results])
    ke = np.array([r.kappa_kT_err for r in results])
    s = np.array([r.sigma_bar for r in results])
    se = np.array([r.sigma_bar_err for r in results])
    chi = np.array([r.reduced_chi2 for r in results])
    qmax = int(np.median([r.q_fit[1] for r in results]))
    print(f"| {label} | {k.mean():.2f} | {100 * (k.mean() / KAPPA - 1):+.1f} | {k.std(ddof=1) if k.size > 1 else 0:.2f} "
          f"| {ke.mean():.2f} | {np.mean(np.abs(k - KAPPA) <= ke):.2f} | {np.max(np.abs(k / KAPPA - 1)) * 100:.1f} "
          f"| {s.mean():.1f} | {np.mean(np.abs(s - sigma_true) <= se):.2f} | {chi.mean():.2f} | {qmax} "
          f"| {gen_s * 1e3:.0f} | {fit_s * 1e3:.1f} |", flush=True)


HEAD = ("| {} | kappa mean (kBT) | bias % | kappa sd | stated err | within err | max abs err % | sigma_bar mean "
        "| sigma_bar within err | chi2_red | q_max | render ms/frame | analyse ms/frame |\n|" + " --- |" * 13)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=8)
    ap.add_argument("--frames", default="50,100,200,400,800")
    ap.add_argument("--quick", action="store_true", help="3 repeats, frames 50,200, fewer conditions")
    ap.add_argument("--table", choices=("1", "2", "both"), default="both")
    ap.add_argument("--conditions", default=None,
                    help="table 2: only the conditions whose label contains one of these comma-separated words")
    a = ap.parse_args()
    reps = 3 if a.quick else a.repeats
    Ns = [50, 200] if a.quick else [int(x) for x in a.frames.split(",")]
    if a.table in ("1", "both"):
        print(f"## Table 1: kappa against the number of frames (R = 8 um, sigma_bar = 50, exposure 10 ms, {reps} seeds)\n")
        print(HEAD.format("frames"))
        stacks = [stack(max(Ns), seed) for seed in range(reps)]
        for n in Ns:
            res, ft = zip(*(fit(f[:n], t) for f, t, _ in stacks))
            row(str(n), res, 50.0, float(np.mean([g for _, _, g in stacks])), float(np.mean(ft)))
    if a.table == "1":
        return
    print(f"\n## Table 2: 200 frames, {reps} seeds per condition\n")
    print(HEAD.format("condition"))
    conds = [("R 5 um", dict(radius_um=5.0)), ("R 8 um", dict()), ("R 12 um", dict(radius_um=12.0)),
             ("R 15 um", dict(radius_um=15.0)), ("exposure 1 ms", dict(exposure_ms=1.0)),
             ("exposure 30 ms", dict(exposure_ms=30.0)), ("exposure 100 ms", dict(exposure_ms=100.0)),
             ("photons / 5", dict(photons=3e5)), ("photons / 10", dict(photons=1.5e5)),
             ("photons / 25", dict(photons=6e4)),
             ("sigma_bar 5", dict(sigma_bar=5.0)), ("sigma_bar 500", dict(sigma_bar=500.0))]
    if a.quick:
        conds = conds[:1] + conds[5:7]
    if a.conditions:
        words = [w.strip() for w in a.conditions.split(",")]
        conds = [c for c in conds if any(w in c[0] for w in words)]
    for label, kw in conds:
        made = [stack(200, 100 + seed, **kw) for seed in range(reps)]
        try:
            res, ft = zip(*(fit(f, t) for f, t, _ in made))
        except ValueError as exc:           # e.g. a ring too dim for the pipeline to find
            print(f"| {label} | no fit: {exc} |" + " |" * 12, flush=True)
            continue
        row(label, res, kw.get("sigma_bar", 50.0), float(np.mean([g for _, _, g in made])), float(np.mean(ft)))
        if label == "exposure 100 ms":
            res, ft = zip(*(fit(f, t, exposure=False) for f, t, _ in made))
            row(label + ", fit without the exposure factor", res, 50.0, 0.0, float(np.mean(ft)))
        if label == "R 8 um":
            res, ft = zip(*(fit(f, t, section=False, blur=False) for f, t, _ in made))
            row(label + ", fit without section and blur", res, 50.0, 0.0, float(np.mean(ft)))


if __name__ == "__main__":
    main()
