"""Subpixel membrane contour from a ring image: polar resampling, radial ridge peak, Fourier smoothing.

Around a centre c the (pre-blurred) image is resampled on rays theta_j, radii r_i (cv2.remap,
bilinear). On every ray the brightest sample is refined by the three-point Gaussian fit
    dr = h (ln I- - ln I+) / (2 (ln I- - 2 ln I0 + ln I+))
(exact for a sampled Gaussian ridge; background is subtracted first). Outliers beyond
3.5 robust sigma of a first fit are dropped and r(theta) is fitted by least squares with
    r(theta) = c0 + sum_{k=1..K} (a_k cos k theta + b_k sin k theta),
which smooths the contour: pixel noise on r would otherwise inflate the arc length. K is
lowered to pi/g when the valid rays leave an angular gap g (a fit with more modes than the
gap supports oscillates wildly inside it).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

INTERP = cv2.INTER_CUBIC      # ray resampling; bilinear would bias undersampled ridges to pixel centres


@dataclass(frozen=True)
class RingContour:
    """Fourier contour about centre (cx, cy) in pixels: r(theta) = design(theta) @ coef."""

    cx: float
    cy: float
    coef: np.ndarray          # (2K+1,): c0, a1, b1, ..., aK, bK
    theta: np.ndarray         # angles of the rays used (valid ones)
    r: np.ndarray             # subpixel peak radius on those rays, px
    residual_px: float        # robust std of r about the fit, px
    n_rays: int               # rays sampled
    peak_contrast: float      # median ring peak above background, ADU
    noise: float              # robust image noise (std), ADU

    @property
    def n_modes(self) -> int:
        return (self.coef.size - 1) // 2

    def radius(self, theta: np.ndarray) -> np.ndarray:
        return fourier_design(theta, self.n_modes) @ self.coef

    def points(self, n: int = 512) -> tuple[np.ndarray, np.ndarray]:
        """n points (x=col, y=row, px) of the smoothed contour, counter-clockwise in (x, y)."""
        t, X = uniform_design(n, self.n_modes)
        r = X @ self.coef
        return self.cx + r * X[:, 1], self.cy + r * X[:, 2]


@lru_cache(maxsize=64)
def uniform_design(n: int, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """Angles 2 pi j / n and their design matrix, cached (read-only arrays)."""
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    X = fourier_design(t, n_modes)
    t.flags.writeable = False
    X.flags.writeable = False
    return t, X


def fourier_design(theta: np.ndarray, n_modes: int) -> np.ndarray:
    """Design matrix [1, cos t, sin t, ..., cos K t, sin K t], shape (len(theta), 2K+1)."""
    z = np.exp(1j * np.asarray(theta, dtype=float))
    zk = np.cumprod(np.broadcast_to(z[:, None], (z.size, n_modes)), axis=1)   # e^{ik theta}
    out = np.empty((z.size, 2 * n_modes + 1))
    out[:, 0] = 1.0
    out[:, 1::2] = zk.real
    out[:, 2::2] = zk.imag
    return out


def _lsq(X: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Least squares by the normal equations (X is well conditioned: rays cover the circle)."""
    return np.linalg.solve(X.T @ X, X.T @ r)


def _robust_std(x: np.ndarray) -> float:
    if not x.size:
        return float("nan")
    return 1.4826 * fast_median(np.abs(x - fast_median(x)))


def fast_median(x: np.ndarray) -> float:
    """Median (upper one for even sizes) by a single partition: np.median's overhead is ~10x."""
    x = np.asarray(x).ravel()
    k = x.size // 2
    return float(np.partition(x, k)[k])


def ring_contour(img: np.ndarray, cx: float, cy: float, r_min: float, r_max: float, *,
                 background: float, noise: float, n_modes: int = 12, dr: float = 0.5,
                 n_rays: int | None = None, min_snr: float = 3.0,
                 prior: RingContour | None = None, half_window: float = 4.0,
                 pick: str = "max", interpolation: int = INTERP) -> RingContour | None:
    """Fit the ring around (cx, cy) (px, in img's coordinates) between radii r_min..r_max.

    With ``prior`` (an earlier fit about the same centre) each ray searches only
    prior.radius(theta) +- half_window, which keeps a touching neighbour's membrane out.
    pick: "max" takes the brightest sample of each ray; "first" the innermost local maximum
    above half the ray's maximum (a vesicle's own membrane comes before its neighbour's).
    img: float32 image, already smoothed to a ridge width of >= 1 px. Rays whose peak is below
    background + min_snr * noise or at the ends of the radial window are left out. Returns None
    when fewer than 2 (2K+1) + 8 rays are valid.
    """
    r_min = max(r_min, 1.0)
    if n_rays is None:
        n_rays = int(np.clip(round(math.pi * r_max), 96, 720))     # a ray every ~2 px
    theta, X_all = uniform_design(n_rays, n_modes)
    if prior is not None:
        cx, cy = prior.cx, prior.cy
        _, Xp = uniform_design(n_rays, prior.n_modes)
        start = np.maximum(Xp @ prior.coef - half_window, 1.0)[:, None]
        n_r = max(int(math.ceil(2.0 * half_window / dr)) + 1, 5)
    else:
        start = np.full((n_rays, 1), r_min)
        n_r = max(int(math.ceil((r_max - r_min) / dr)) + 1, 5)
    rr = start + dr * np.arange(n_r)[None, :]                  # (n_rays, n_r)
    _, X1 = uniform_design(n_rays, 1)
    mx = (cx + X1[:, 1:2] * rr).astype(np.float32)
    my = (cy + X1[:, 2:3] * rr).astype(np.float32)
    prof = cv2.remap(img, mx, my, interpolation=interpolation, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=float(background))
    rows = np.arange(n_rays)
    if pick == "first":
        top = prof.max(axis=1, keepdims=True)
        thr = np.maximum(background + 0.5 * (top - background), background + min_snr * noise)
        mid = prof[:, 1:-1]
        is_max = (mid >= prof[:, :-2]) & (mid > prof[:, 2:]) & (mid > thr)
        j = np.argmax(is_max, axis=1) + 1
        peak = prof[rows, j]
        valid = is_max.any(axis=1)
    elif pick == "max":
        j = np.argmax(prof, axis=1)
        peak = prof[rows, j]
        valid = (j > 0) & (j < n_r - 1) & (peak > background + min_snr * noise)
    else:
        raise ValueError(f"pick: must be 'max' or 'first', got {pick!r}")
    jj = np.clip(j, 1, n_r - 2)
    floor = background - 0.5 * noise         # keeps logs finite; ridge values are far above
    lm = np.log(np.maximum(prof[rows, jj - 1] - floor, 1e-6))
    l0 = np.log(np.maximum(prof[rows, jj] - floor, 1e-6))
    lp = np.log(np.maximum(prof[rows, jj + 1] - floor, 1e-6))
    den = lm - 2.0 * l0 + lp
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(den < 0, 0.5 * (lm - lp) / den, 0.0)
    off = np.clip(off, -0.5, 0.5)
    r = start[:, 0] + dr * (jj + off)
    th, r = theta[valid], r[valid]
    if th.size < 16:
        return None
    # a gap of g radians without valid rays supports about pi/g modes: fewer keep the fit stable
    gap = float(np.max(np.diff(np.append(th, th[0] + 2.0 * math.pi))))
    k_fit = max(2, min(n_modes, int(math.pi / gap), (th.size - 10) // 4))     # 2 (2k + 1) + 8 <= rays
    p = 2 * k_fit + 1
    if th.size < 2 * p + 8:
        return None
    X = X_all[valid][:, :p]
    coef = _lsq(X, r)
    res = r - X @ coef
    s = _robust_std(res)
    keep = np.abs(res) <= 3.5 * max(s, 0.05)
    if keep.sum() < th.size and keep.sum() >= 2 * p + 8:
        th, r, X = th[keep], r[keep], X[keep]
        coef = _lsq(X, r)
        res = r - X @ coef
        s = _robust_std(res)
    return RingContour(cx=float(cx), cy=float(cy), coef=coef, theta=th, r=r, residual_px=s,
                       n_rays=n_rays, peak_contrast=fast_median(peak[valid]) - background,
                       noise=float(noise))
