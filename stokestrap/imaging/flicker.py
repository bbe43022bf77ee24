"""Flicker spectroscopy: bending rigidity kappa and tension sigma from a stack of frames of one vesicle.

Per frame the equatorial contour r(phi) = c0 + sum_q (a_q cos q phi + b_q sin q phi) is the
pipeline's subpixel ring (imaging.measure); its modes c_q = (a_q - i b_q) / (2 c0) are
normalised by that frame's mean radius. The static spectrum P_q = <|c_q - <c_q>|^2> (frames
N/(N - 1)) is fitted, q = q_min..q_max, by the quasi-spherical theory (bisolver's
``equatorial_spectrum``: the spherical-harmonic sum of Gracia et al. 2010 / Faizi et al. 2020)
averaged over the optical section's depth and with each mode l's variance multiplied by the exposure factor f(Gamma_l tau) of Pecreaux et
al. 2004, Gamma_l = kappa E_l l (l + 1) / (mu R^3 Z_l) (Milner & Safran 1987). The fit is
weighted least squares in log P with the standard error of each P_q from its integrated
autocorrelation time (frames may be correlated), on log kappa and log(sigma_bar + 6); the errors come from the
fit's covariance, scaled up by the reduced chi^2 when it exceeds 1. The lateral blur along the
contour (PSF, the pixel's box and the pipeline's pre-blur) is in the model, and so is the
contour's white noise, a constant floor n fitted with kappa and sigma (its estimate from the
ray scatter, sigma_r^2 / (n_eff R^2), missed it by 0.25x to 1.6x on rendered stacks, and
subtracting that biased kappa by up to 6 %). docs/flicker.md: equations, tests, accuracy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from ..constants import K_BOLTZMANN_J_PER_K, MU_OUT_PA_S, TEMPERATURE_K
from .measure import PRE_BLUR_PX, check_pixel_size, measure

N_MODES = 40            # contour modes fitted per frame (the pipeline's most)
MIN_FRAMES = 16
PIXEL_BOX_VARIANCE = 1.0 / 12.0   # a pixel integrates over its width: variance 1/12 px^2


@dataclass
class ContourModes:
    """Per-frame contour modes of one vesicle: c (n_ok, K - 1) complex for q = 2..K, radius (n_ok,) px,
    noise (n_ok,) the per-mode noise power sigma_r^2 / (n_eff R^2), frames: the indices kept."""

    c: np.ndarray
    radius_px: np.ndarray
    noise: np.ndarray
    frames: np.ndarray
    n_frames: int
    q: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.q = np.arange(2, 2 + self.c.shape[1])


def contour_modes(frames, pixel_size_um: float, *, n_modes: int = N_MODES,
                  progress: Callable[[Iterable], Iterable] | None = None) -> ContourModes:
    """The equatorial contour modes q = 2..n_modes of the vesicle in every frame (tracked frame to frame)."""
    check_pixel_size(pixel_size_um)
    frames = np.asarray(frames)
    if frames.ndim != 3:
        raise ValueError(f"frames: must be a stack (n, H, W), got shape {frames.shape}")
    rows, R, noise, kept = [], [], [], []
    prev = None
    it = range(len(frames)) if progress is None else progress(range(len(frames)))
    for i in it:
        m = measure(frames[i], pixel_size_um, n_modes=n_modes, previous=prev)
        if not m.ok or m.ring_px is None:
            prev = None
            continue
        prev = m
        c = m.ring_px
        r0 = float(c.coef[0])
        a, b = c.coef[1::2], c.coef[2::2]
        rows.append((a[1:] - 1j * b[1:]) / (2.0 * r0))
        n_eff = max(min(c.theta.size, 2 * math.pi * r0 / (2.0 * math.sqrt(math.pi) * PRE_BLUR_PX)), 1.0)
        R.append(r0)
        noise.append(c.residual_px ** 2 / (n_eff * r0 ** 2))
        kept.append(i)
    if not rows:
        raise ValueError("frames: no frame has a usable vesicle contour")
    K = min(len(r) for r in rows)
    return ContourModes(c=np.array([r[:K] for r in rows]), radius_px=np.array(R), noise=np.array(noise),
                        frames=np.array(kept), n_frames=len(frames))


def correlated_standard_error(x: np.ndarray, window_factor: float = 5.0) -> np.ndarray:
    """Standard error of the mean of each column of x (n, k) for correlated samples:
    std sqrt(2 tau_int / n), tau_int = 1/2 + sum_{t=1..W} rho(t) with Sokal's automatic window
    (the smallest W >= window_factor tau_int(W); Sokal 1997, Madras & Sokal 1988)."""
    x = np.asarray(x, float)
    n = x.shape[0]
    d = x - x.mean(axis=0)
    var = np.mean(d * d, axis=0)
    f = np.fft.rfft(d, n=2 * n, axis=0)
    acf = np.fft.irfft(f * np.conj(f), axis=0)[:n] / (n * np.where(var > 0, var, 1.0))
    tau = np.full(x.shape[1], 0.5)
    for j in range(x.shape[1]):
        cum = 0.5 + np.cumsum(acf[1:, j])
        ok = np.nonzero(np.arange(1, n) >= window_factor * cum)[0]
        tau[j] = max(0.5, cum[ok[0]] if ok.size else cum[-1])
    return np.sqrt(var * 2.0 * tau / n) * math.sqrt(n / (n - 1.0))


@dataclass
class FlickerResult:
    """kappa (k_B T and J), sigma (N/m) and sigma_bar = sigma R^2 / kappa with 1-sigma errors;
    ``spectrum``: one row per q (power, its standard error, the fitted noise floor, the fitted
    model including that floor, whether the fit used it)."""

    kappa_kT: float
    kappa_kT_err: float
    sigma: float
    sigma_err: float
    sigma_bar: float
    sigma_bar_err: float
    radius_um: float
    blur_um: float
    temperature_K: float
    exposure_ms: float
    n_frames: int
    n_used_frames: int
    q_fit: tuple[int, int]
    reduced_chi2: float
    spectrum: "object"          # pandas.DataFrame

    @property
    def kappa_J(self) -> float:
        return self.kappa_kT * K_BOLTZMANN_J_PER_K * self.temperature_K

    def summary(self) -> str:
        return (f"kappa = {self.kappa_kT:.2f} +- {self.kappa_kT_err:.2f} kBT, sigma = {self.sigma:.3g} +- "
                f"{self.sigma_err:.2g} N/m (sigma_bar {self.sigma_bar:.3g} +- {self.sigma_bar_err:.2g}), "
                f"R = {self.radius_um:.2f} um, q {self.q_fit[0]}..{self.q_fit[1]}, "
                f"{self.n_used_frames} of {self.n_frames} frames, reduced chi2 {self.reduced_chi2:.2f}")

    def plot(self, out: str | Path | None = None):
        """Measured spectrum with errors, the fit and the contour noise (log-log); returns the Figure."""
        from matplotlib.figure import Figure      # no pyplot: no backend chosen, no figure kept
        s = self.spectrum
        fig = Figure(figsize=(6, 4.2))
        ax = fig.subplots()
        used = s["used"].to_numpy()
        ax.errorbar(s["q"][used], s["power"][used], yerr=s["power_err"][used], fmt="o", ms=4, color="k",
                    label="measured (fitted)")
        ax.errorbar(s["q"][~used], s["power"][~used], yerr=s["power_err"][~used], fmt="o", ms=4, mfc="none",
                    color="0.5", label="measured (not fitted)")
        ax.plot(s["q"], s["model"], "-", color="tab:red",
                label=f"fit: kappa {self.kappa_kT:.1f} +- {self.kappa_kT_err:.1f} kBT, sigma_bar {self.sigma_bar:.3g}")
        ax.plot(s["q"], s["noise"], ":", color="tab:blue", label="fitted noise floor")
        from matplotlib.ticker import NullFormatter, ScalarFormatter
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xticks([t for t in (2, 3, 5, 10, 20, 30, 40) if t <= s["q"].max()])
        ax.xaxis.set_major_formatter(ScalarFormatter())
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("q (equatorial mode)")
        ax.set_ylabel(r"$\langle|c_q|^2\rangle$")
        ax.set_title(f"flicker: R = {self.radius_um:.1f} um, exposure {self.exposure_ms:g} ms, "
                     f"{self.n_used_frames} frames", fontsize=9)
        ax.legend(fontsize=7)
        fig.tight_layout()
        if out is not None:
            fig.savefig(out, dpi=120)
        return fig


def _model(q: np.ndarray, log_kappa_kT: float, log_s6: float, R_m: float, kT_J: float, tau_s: float,
           viscosity_pa_s: float, lam: float, section_m: float, blur_m: float) -> np.ndarray:
    """The theory's spectrum as this microscope and pipeline see it: over the exposure and the
    optical section, and times exp(-(q s / R)^2), the lateral blur s along the contour."""
    import bisolver
    kappa_kT = math.exp(log_kappa_kT)
    t_unit = viscosity_pa_s * R_m ** 3 / (kappa_kT * kT_J)        # mu R^3 / kappa, s
    P = bisolver.equatorial_spectrum(q, math.exp(log_s6) - 6.0, 1.0 / kappa_kT, lam=lam,
                                     exposure=tau_s / t_unit, section=section_m / R_m)
    return P * np.exp(-(np.asarray(q) * blur_m / R_m) ** 2)


def fit_spectrum(q, power, power_err, *, radius_um: float, temperature_K: float, exposure_ms: float,
                 viscosity_pa_s: float, lam: float, section_sigma_um: float = 0.0,
                 blur_um: float = 0.0, noise0: float = 0.0) -> tuple[np.ndarray, np.ndarray, float]:
    """Weighted least squares of log P_q with P_q = model + n: parameters (log kappa_kT,
    log(sigma_bar + 6), n >= 0, the contour's white noise floor, started at ``noise0``);
    returns them, their covariance and the reduced chi^2."""
    from scipy.optimize import least_squares
    q = np.asarray(q, int)
    P, dP = np.asarray(power, float), np.asarray(power_err, float)
    args = (radius_um * 1e-6, K_BOLTZMANN_J_PER_K * temperature_K, exposure_ms * 1e-3, viscosity_pa_s, lam,
            section_sigma_um * 1e-6, blur_um * 1e-6)
    w = P / dP
    scale = float(P.min())                     # n in units of the smallest power: a well-scaled parameter

    def res(p):
        return (np.log(P) - np.log(_model(q, p[0], p[1], *args) + p[2] * scale)) * w

    # start: the q = 2 mode sets kappa at a moderate tension; a coarse scan of the tension first
    k0 = float(np.clip(1.0 / (P[0] * 24.0), 0.2, 5e3))
    n0 = float(np.clip(noise0 / scale, 0.0, 0.5))
    starts = [(math.log(k0), s, n0) for s in np.log(np.array([0.5, 10, 100, 1e3, 1e4]) + 6)]
    bounds = ([math.log(0.1), -20.0, 0.0], [math.log(1e4), 25.0, 1.0])   # kappa 0.1..1e4 kT; n below every P_q
    best = min((least_squares(res, x0, method="trf", bounds=bounds, xtol=1e-12, ftol=1e-12) for x0 in starts),
               key=lambda r: r.cost)
    dof = max(q.size - 3, 1)
    chi2 = 2.0 * best.cost / dof
    J = best.jac
    cov = np.linalg.pinv(J.T @ J) * max(chi2, 1.0)
    x = best.x.copy()
    x[2] *= scale
    cov[2, :] *= scale
    cov[:, 2] *= scale
    return x, cov, float(chi2)


def flicker(frames, pixel_size_um: float, exposure_ms: float, temperature_K: float = TEMPERATURE_K, *,
            viscosity_pa_s: float = MU_OUT_PA_S, lam: float = 1.0, section_sigma_um: float = 0.0,
            psf_sigma_um: float = 0.0,
            q_min: int = 2, q_max: int | None = None,
            n_modes: int = N_MODES, progress: Callable[[Iterable], Iterable] | None = None) -> FlickerResult:
    """Bending rigidity and tension of one vesicle from its equatorial fluctuations in a stack.

    frames: (n, H, W) stack (or a path read by stokestrap.read_stack) of one quasi-spherical
    vesicle at rest, n >= 16; pixel_size_um: object-space pixel (um); exposure_ms: the camera's
    integration time (ms; 0 for instantaneous frames); temperature_K; viscosity_pa_s: outer
    viscosity (Pa s; default the paper's medium, 0.030); lam: inner/outer viscosity ratio;
    section_sigma_um: Gaussian sigma (um) of the focal plane's axial weight (the contour averages
    the membrane over it; a confocal Camera's ``sigma_z_um``; 0: an ideal equatorial cut);
    q_min, q_max: the fitted modes (q_max default: every mode the contours have, at most
    n_modes; the noise floor is fitted). Returns a FlickerResult.
    """
    import pandas as pd

    if isinstance(frames, (str, Path)):
        from .stack import read_stack
        frames = read_stack(frames)[0]
    if not (isinstance(exposure_ms, (int, float)) and math.isfinite(exposure_ms) and exposure_ms >= 0):
        raise ValueError(f"exposure_ms: must be a finite number >= 0 (ms), got {exposure_ms!r}")
    if not (isinstance(temperature_K, (int, float)) and 200.0 <= temperature_K <= 400.0):
        raise ValueError(f"temperature_K: must be in [200, 400] K, got {temperature_K!r}")
    if not (isinstance(viscosity_pa_s, (int, float)) and 1e-4 <= viscosity_pa_s <= 10.0):
        raise ValueError(f"viscosity_pa_s: must be in [1e-4, 10] Pa s, got {viscosity_pa_s!r}")
    if not (isinstance(lam, (int, float)) and 0.0 <= lam <= 100.0):
        raise ValueError(f"lam: must be in [0, 100], got {lam!r}")
    if not (isinstance(section_sigma_um, (int, float)) and 0.0 <= section_sigma_um <= 5.0):
        raise ValueError(f"section_sigma_um: must be in [0, 5] um, got {section_sigma_um!r}")
    if not (isinstance(psf_sigma_um, (int, float)) and 0.0 <= psf_sigma_um <= 5.0):
        raise ValueError(f"psf_sigma_um: must be in [0, 5] um, got {psf_sigma_um!r}")
    if not 4 <= n_modes <= 40:
        raise ValueError(f"n_modes: must be an integer in [4, 40], got {n_modes!r}")
    if not (isinstance(q_min, (int, np.integer)) and 2 <= q_min <= n_modes - 2):
        raise ValueError(f"q_min: must be an integer in [2, {n_modes - 2}], got {q_min!r}")
    if q_max is not None and not (isinstance(q_max, (int, np.integer)) and q_min + 2 <= q_max <= n_modes):
        raise ValueError(f"q_max: must be an integer in [q_min + 2, {n_modes}] = [{q_min + 2}, {n_modes}], "
                         f"got {q_max!r}")
    frames = np.asarray(frames)
    if frames.ndim != 3 or len(frames) < MIN_FRAMES:
        raise ValueError(f"frames: need a stack of at least {MIN_FRAMES} frames (n, H, W), got shape {frames.shape}")
    cm = contour_modes(frames, pixel_size_um, n_modes=n_modes, progress=progress)
    n = len(cm.frames)
    if n < MIN_FRAMES:
        raise ValueError(f"frames: only {n} of {len(frames)} frames have a usable contour; need {MIN_FRAMES}")
    dev = cm.c - cm.c.mean(axis=0)
    sq = np.abs(dev) ** 2 * (n / (n - 1.0))
    power = sq.mean(axis=0)
    err = correlated_standard_error(sq)
    q = cm.q
    if q_max is None:
        q_max = int(q[-1])
    elif q_max > q[-1]:
        raise ValueError(f"q_max: the contours have modes up to {int(q[-1])} only (fewer rays than {q_max} modes need), "
                         f"got {q_max}")
    used = (q >= q_min) & (q <= q_max)
    R_um = float(np.mean(cm.radius_px)) * pixel_size_um
    blur_um = math.hypot(psf_sigma_um, pixel_size_um * math.sqrt(PRE_BLUR_PX ** 2 + PIXEL_BOX_VARIANCE))
    x, cov, chi2 = fit_spectrum(q[used], power[used], err[used], radius_um=R_um, temperature_K=temperature_K,
                                exposure_ms=exposure_ms, viscosity_pa_s=viscosity_pa_s, lam=lam,
                                section_sigma_um=section_sigma_um, blur_um=blur_um, noise0=float(np.mean(cm.noise)))
    kappa_kT = math.exp(x[0])
    s_bar = math.exp(x[1]) - 6.0
    kappa_err = kappa_kT * math.sqrt(cov[0, 0])
    s_bar_err = math.exp(x[1]) * math.sqrt(cov[1, 1])
    kT = K_BOLTZMANN_J_PER_K * temperature_K
    R_m = R_um * 1e-6
    sigma = s_bar * kappa_kT * kT / R_m ** 2
    # sigma = sigma_bar kappa / R^2: both fitted (log) parameters carry its error
    g = np.array([sigma, math.exp(x[1]) * kappa_kT * kT / R_m ** 2, 0.0])
    sigma_err = float(math.sqrt(max(g @ cov @ g, 0.0)))
    noise = float(x[2])
    model = _model(q, x[0], x[1], R_m, kT, exposure_ms * 1e-3, viscosity_pa_s, lam, section_sigma_um * 1e-6,
                   blur_um * 1e-6) + noise
    spectrum = pd.DataFrame({"q": q, "power": power, "power_err": err, "noise": np.full(q.size, noise),
                             "model": model, "used": used})
    return FlickerResult(kappa_kT=kappa_kT, kappa_kT_err=kappa_err, sigma=sigma, sigma_err=sigma_err,
                         sigma_bar=s_bar, sigma_bar_err=s_bar_err, radius_um=R_um, blur_um=blur_um, temperature_K=float(temperature_K),
                         exposure_ms=float(exposure_ms), n_frames=cm.n_frames, n_used_frames=n,
                         q_fit=(int(q_min), int(q_max)), reduced_chi2=chi2, spectrum=spectrum)
