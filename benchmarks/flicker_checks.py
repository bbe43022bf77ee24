"""Where flicker errors could come from, each part checked on its own (docs/flicker.md).

Run:  python benchmarks/flicker_checks.py [--frames 120] [--seeds 6]
One thread; kappa = 22.3 kBT, sigma_bar = 50.
1. Transfer: rendered fluctuating vesicles (R = 8 um, confocal default camera) measured by the
   pipeline; each measured c_q regressed on the exact section-averaged c_q of the same shape
   (the gain), against the blur formula exp(-(q s / R)^2 / 2), s^2 = PSF^2 + (1 + 1/12) px^2.
2. Section model: <|c_q|^2> of the exact section-averaged contours of sampled shapes over
   bisolver.equatorial_spectrum(..., section=) (mean ratio and its standard error).
3. Estimator without the camera: exposure-averaged modes (R = 6 um, 30 ms, frames 2 s apart),
   contours of the exact equator, fitted by stokestrap.imaging.flicker.fit_spectrum.
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse   # noqa: E402
import math       # noqa: E402

import numpy as np   # noqa: E402

import bisolver      # noqa: E402
import stokestrap    # noqa: E402
from stokestrap.constants import K_BOLTZMANN_J_PER_K, MU_OUT_PA_S   # noqa: E402
from stokestrap.imaging.flicker import contour_modes, correlated_standard_error, fit_spectrum   # noqa: E402

KAPPA, SIGMA_BAR, T_K = 22.3, 50.0, 295.15


def section_weights(grid, R_um: float, sz_um: float) -> np.ndarray:
    """Ring weights of a Gaussian optical section (uniform membrane area per dz)."""
    w = np.exp(-0.5 * (np.cos(grid.theta) * R_um / sz_um) ** 2) * np.sin(grid.theta)
    return w / w.sum()


def transfer(frames: int) -> None:
    R = 8.0
    cam = stokestrap.Camera(shape=(216, 216), sectioning="confocal")
    g = bisolver.SphericalGrid(l_max=64, n_theta=256, n_phi=512)
    m = bisolver.ThermalModes(g.l, SIGMA_BAR, 1 / KAPPA, rng=np.random.default_rng(0))
    w = section_weights(g, R, cam.sigma_z_um)
    shots, exact = [], []
    for k in range(frames):
        m.u = np.sqrt(m.variance) * m.rng.standard_normal(m.l.size)
        rr = 1 + g.ring_radius(m.u)
        c = np.fft.rfft((w[:, None] * rr * np.sin(g.theta)[:, None]).sum(0)) / g.n_phi
        exact.append(c[2:42] / c[0].real)
        v, f = g.mesh(rr)
        shots.append(stokestrap.render_frame(v * R, f, cam, focal_z_um=0.0, rng=k))
    cm = contour_modes(np.array(shots), 0.16)
    C = cm.c
    E = np.array(exact)[cm.frames][:, :C.shape[1]]
    s = math.hypot(cam.lateral_sigma_um, 0.16 * math.sqrt(1 + 1 / 12))
    print(f"## 1. Transfer ({len(cm.frames)} frames; formula s = {s:.3f} um)\n\n| q | measured gain | formula |\n|---|---|---|")
    for q in (2, 5, 8, 12, 16, 20, 25, 30, 35):
        gain = np.vdot(E[:, q - 2], C[:, q - 2]) / np.vdot(E[:, q - 2], E[:, q - 2])
        print(f"| {q} | {gain.real:.3f} | {math.exp(-0.5 * (q * s / R) ** 2):.3f} |", flush=True)


def section_model(frames: int) -> None:
    R, sz = 8.0, stokestrap.Camera(sectioning="confocal").sigma_z_um
    g = bisolver.SphericalGrid(l_max=64, n_theta=256, n_phi=256)
    m = bisolver.ThermalModes(g.l, SIGMA_BAR, 1 / KAPPA, rng=np.random.default_rng(0))
    w = section_weights(g, R, sz)
    q = np.arange(2, 30)
    acc = np.zeros(q.size)
    for _ in range(frames):
        m.u = np.sqrt(m.variance) * m.rng.standard_normal(m.l.size)
        c = np.fft.rfft((w[:, None] * (1 + g.ring_radius(m.u))).sum(0)) / g.n_phi
        acc += np.abs(c[q] / c[0].real) ** 2
    ratio = acc / frames / bisolver.equatorial_spectrum(q, SIGMA_BAR, 1 / KAPPA, section=sz / R, l_max=64)
    print(f"\n## 2. Section model ({frames} shapes, q 2..29): sampled / theory = {ratio.mean():.4f} "
          f"+- {1 / math.sqrt(frames * q.size):.4f}", flush=True)


def pure_estimator(seeds: int) -> None:
    R, ex, n = 6.0, 30.0, 200
    t_unit = MU_OUT_PA_S * (R * 1e-6) ** 3 / (KAPPA * K_BOLTZMANN_J_PER_K * T_K)
    g = bisolver.SphericalGrid(l_max=64, n_theta=128, n_phi=256)
    ks = []
    for seed in range(seeds):
        m = bisolver.ThermalModes(g.l, SIGMA_BAR, 1 / KAPPA, rng=np.random.default_rng(10 + seed))
        C = []
        for _ in range(n):
            c = np.fft.rfft(1 + g.ring_radius(m.exposure_mean(ex * 1e-3 / t_unit))[g.n_theta // 2]) / g.n_phi
            C.append(c[2:29] / c[0].real)
            m.advance((2.0 - ex * 1e-3) / t_unit)
        C = np.array(C)
        sq = np.abs(C - C.mean(0)) ** 2 * n / (n - 1)
        x, _, _ = fit_spectrum(np.arange(2, 29), sq.mean(0), correlated_standard_error(sq), radius_um=R,
                               temperature_K=T_K, exposure_ms=ex, viscosity_pa_s=MU_OUT_PA_S, lam=1.0)
        ks.append(math.exp(x[0]))
    ks = np.array(ks)
    print(f"\n## 3. Estimator without the camera ({seeds} seeds of {n} frames): kappa = {ks.mean():.2f} "
          f"+- {ks.std(ddof=1) / math.sqrt(seeds):.2f} kBT (true {KAPPA})", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--seeds", type=int, default=6)
    a = ap.parse_args()
    transfer(a.frames)
    section_model(10 * a.frames)
    pure_estimator(a.seeds)


if __name__ == "__main__":
    main()
