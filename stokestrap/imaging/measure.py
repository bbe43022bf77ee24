"""measure: centroid, extents, D, nu and a of one vesicle in a fluorescence frame.

Pipeline (timings: docs/imaging.md, "Speed"): coarse detection on a 4x-binned copy (median background,
MAD noise, threshold at 40% of the peak, largest connected component) -> region of interest,
Gaussian pre-blur (1 px) -> ring contour on 128 rays about the coarse centre, then on rays
every ~2 px about the refined centre within +-4 px of the first contour (contour.ring_contour) -> 256-point
smoothed contour -> centroid (area centroid), lx, ly (extents along x, y), D = (lx-ly)/(lx+ly)
-> nu and a as the solid of revolution about the contour's long axis (axisymmetric).

Coordinates: x = columns, y = rows, in um with the image centre at ``center_um`` (the camera's
convention, stokestrap.image_coordinates); x_px, y_px are pixel coordinates with (0, 0)
the centre of the top-left pixel.

Uncertainties (1 sigma, from the ray residual sigma_r and N_eff = min(N_rays, L / (2 sqrt(pi) s))
independent rays for a contour of length L px pre-blurred by s px; p = 2K+1 fit parameters):
centroid sigma_r sqrt(2/N_eff); each extent sqrt(2) sigma_r sqrt(p/N_eff); D by propagation;
nu and a by linear propagation of the Fourier-coefficient covariance sigma_r^2 (X^T X)^-1 N/N_eff
(finite differences of the solid of revolution, _nu_a_sigma).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from ..config import show
from ..image_coordinates import lab_to_pixel, pixel_to_lab_um
from .axisymmetric import frustum_terms, polygon_moments, principal_axis_angle, revolve_contour
from .contour import RingContour, fast_median, fourier_design, ring_contour, uniform_design

PRE_BLUR_PX = 1.0
NOISE_BLUR_FACTOR = 1.0 / (2.0 * math.sqrt(math.pi) * PRE_BLUR_PX)   # white-noise std after the blur
COARSE_NOISE_FACTOR = 0.28    # the same for the coarse copy's 1 px blur, 1 / (2 sqrt(pi)), as used


@dataclass(frozen=True)
class MeasureSettings:
    """The thresholds of measure() that decide what is found and how it is flagged (px of the
    frame unless named; fractions dimensionless). Defaults: docs/imaging.md, "Measurement"."""

    # coarse detection on a binned copy
    coarse_size_px: int = 128                # the frame is binned to about this size
    coarse_detect_sigmas: float = 4.0        # something is there: the blurred peak this many noise sigma up
    coarse_threshold_fraction: float = 0.4   # the ring: brighter than this fraction of peak - background ...
    coarse_floor_sigmas: float = 3.0         # ... and than this many noise sigma
    coarse_min_area_px: int = 3              # smallest component (binned pixels)
    fragment_merge_growth: float = 0.3       # fragments inside the chosen box grown by this fraction join it
    # contour
    first_pass_modes: int = 8                # Fourier modes of the first, coarse contour
    first_pass_rays: int = 128
    second_pass_window_px: float = 4.0       # second pass: +- this about the first contour ...
    second_pass_window_max_extra_px: float = 6.0   # ... plus what the first may miss at the tips, at most this
    # tracking (previous=)
    track_margin_px: float = 14.0            # region of interest beyond the previous contour
    track_half_window_px: float = 6.0        # rays within +- this of the previous contour
    track_min_ray_fraction: float = 0.9      # fewer valid rays: the track is lost, cold start
    # flags
    edge_margin_px: int = 2                  # touches_edge: the contour within this of the border pixels
    incomplete_ray_fraction: float = 0.7     # incomplete_ring: fewer valid rays than this fraction
    rough_residual_fraction: float = 0.05    # rough_contour: ray residual above this fraction of R
    filled_box_fraction: float = 0.3         # filled: the box of +- 0.3 R about the centre ...
    filled_contrast_fraction: float = 0.7    # ... brighter than this fraction of the ring contrast


DEFAULT_SETTINGS = MeasureSettings()


@dataclass
class Measurement:
    """One vesicle in one frame. Lengths in um (x = columns, y = rows); NaN when not found."""

    x_um: float = math.nan
    y_um: float = math.nan
    lx_um: float = math.nan
    ly_um: float = math.nan
    D: float = math.nan
    nu: float = math.nan
    a_um: float = math.nan
    contour_um: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    ok: bool = False
    flags: tuple[str, ...] = ()
    sigma_x_um: float = math.nan
    sigma_y_um: float = math.nan
    sigma_lx_um: float = math.nan
    sigma_ly_um: float = math.nan
    sigma_D: float = math.nan
    sigma_nu: float = math.nan
    sigma_a_um: float = math.nan
    x_px: float = math.nan
    y_px: float = math.nan
    axis_angle_deg: float = math.nan   # long axis from +x towards +y (rows), degrees
    residual_um: float = math.nan      # robust scatter of the ray peaks about the smooth contour
    snr: float = math.nan              # ring peak above background / pixel noise
    n_rays: int = 0                    # valid rays in the fit
    background_adu: float = math.nan   # background level and pixel noise used
    noise_adu: float = math.nan
    ring_px: RingContour | None = field(default=None, repr=False)   # fitted contour, frame pixels

    def as_dict(self) -> dict:
        d = {k: getattr(self, k) for k in self.__dataclass_fields__ if k not in ("contour_um", "ring_px")}
        d["flags"] = ",".join(self.flags)
        return d


@dataclass(frozen=True)
class RingFit:
    """Where a ring search ended: the fitted contour in its region of interest, or why none.

    ring: the contour in ROI pixels, None when the search failed (``failure`` says why:
    "not_found", "no_ring", or "lost" for a tracked ring); roi: the pre-blurred region;
    col0, row0: its top-left pixel in the frame; background_adu, noise_adu: the levels the
    fit used (noise per pixel, before the pre-blur).
    """

    ring: RingContour | None
    failure: str = ""
    roi: np.ndarray | None = field(default=None, repr=False)
    col0: int = 0
    row0: int = 0
    background_adu: float = math.nan
    noise_adu: float = math.nan


MAX_PIXEL_SIZE_UM = 1e4     # (a centimetre: anything larger is a unit mistake)


def check_pixel_size(value, name: str = "pixel_size_um") -> float:
    """``value`` as a pixel size in um, or ValueError naming ``name`` (value shown short)."""
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
            or not (math.isfinite(value) and 0 < value <= MAX_PIXEL_SIZE_UM)):
        raise ValueError(f"{name}: must be a finite number in (0, {MAX_PIXEL_SIZE_UM:g}] um, got {show(value)}")
    return float(value)


def _as_image(frame) -> np.ndarray:
    try:
        a = np.asarray(frame)
    except (ValueError, TypeError, RecursionError, OverflowError) as exc:
        raise ValueError(f"frame: must be a 2-D image (H, W) array, got a {type(frame).__name__} that is not one "
                         f"({type(exc).__name__})") from None
    if a.ndim == 3 and a.shape[2] in (3, 4):
        raise ValueError(f"frame: must be a 2-D grey image, got a colour image of shape {a.shape}")
    if a.ndim != 2:
        raise ValueError(f"frame: must be a 2-D image (H, W), got shape {a.shape}")
    if min(a.shape) < 16:
        raise ValueError(f"frame: must be at least 16x16 pixels, got {a.shape}")
    if not (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating) or a.dtype == bool):
        raise ValueError(f"frame: must be numeric, got dtype {a.dtype}")
    if a.dtype == bool or a.dtype.itemsize > 4 or a.dtype in (np.int8, np.int32, np.uint32, np.float16):
        a = a.astype(np.float32)
    if np.issubdtype(a.dtype, np.floating) and not np.all(np.isfinite(a)):
        raise ValueError("frame: contains NaN or inf")
    return a


def coarse_find(img: np.ndarray, guess_px: tuple[float, float] | None = None,
                settings: MeasureSettings = DEFAULT_SETTINGS):
    """Coarse ring location on a binned copy: (cx, cy, half_w, half_h) px, background, noise (px std).

    Returns None when nothing stands out of the background.
    """
    s = settings
    H, W = img.shape
    b = max(1, int(round(max(H, W) / s.coarse_size_px)))
    Hc, Wc = H // b, W // b
    small = cv2.resize(img[:Hc * b, :Wc * b], (Wc, Hc), interpolation=cv2.INTER_AREA).astype(np.float32)
    flat = small[::2, ::2].ravel()
    bg = fast_median(flat)
    noise_c = 1.4826 * fast_median(np.abs(flat - bg))
    sm = cv2.GaussianBlur(small, (0, 0), 1.0)
    peak = float(sm.max())
    noise_full = max(noise_c * b, 1e-6)
    if peak - bg < s.coarse_detect_sigmas * max(noise_c, 1e-6) * COARSE_NOISE_FACTOR + 1e-6 * abs(bg):
        return None
    thr = bg + max(s.coarse_threshold_fraction * (peak - bg), s.coarse_floor_sigmas * noise_c * COARSE_NOISE_FACTOR)
    mask = (sm > thr).astype(np.uint8)
    n, lab, stats, cent = cv2.connectedComponentsWithStats(mask, connectivity=8)
    if n <= 1:
        return None
    st = stats[1:]
    big = st[:, cv2.CC_STAT_AREA] >= s.coarse_min_area_px
    if not big.any():
        return None
    boxarea = st[:, cv2.CC_STAT_WIDTH] * st[:, cv2.CC_STAT_HEIGHT] * big
    if guess_px is not None:
        gc, gr = guess_px[0] / b, guess_px[1] / b
        d = np.hypot(cent[1:, 0] - gc, cent[1:, 1] - gr)
        score = np.where(big, boxarea / (1.0 + d), -1)
        i = int(np.argmax(score))
    else:
        i = int(np.argmax(boxarea))
    x0, y0 = st[i, cv2.CC_STAT_LEFT], st[i, cv2.CC_STAT_TOP]
    x1, y1 = x0 + st[i, cv2.CC_STAT_WIDTH], y0 + st[i, cv2.CC_STAT_HEIGHT]
    # merge fragments of a broken ring lying inside the chosen box (grown)
    gx, gy = s.fragment_merge_growth * (x1 - x0), s.fragment_merge_growth * (y1 - y0)
    inside = big & (cent[1:, 0] > x0 - gx) & (cent[1:, 0] < x1 + gx) & (cent[1:, 1] > y0 - gy) & (cent[1:, 1] < y1 + gy)
    x0 = min(x0, st[inside, 0].min()); y0 = min(y0, st[inside, 1].min())
    x1 = max(x1, (st[inside, 0] + st[inside, 2]).max()); y1 = max(y1, (st[inside, 1] + st[inside, 3]).max())
    cx, cy = 0.5 * (x0 + x1) * b - 0.5, 0.5 * (y0 + y1) * b - 0.5
    return (cx, cy, 0.5 * (x1 - x0) * b, 0.5 * (y1 - y0) * b), bg, noise_full


def _nu_a_sigma(c: RingContour, cov: np.ndarray, phi: float | None = None, n: int = 96) -> tuple[float, float]:
    """1-sigma of nu and a (px) by linear propagation of the Fourier-coefficient covariance.

    The contour is revolved about its long axis through the fit centre; the halves are the
    polar ranges [phi, phi + pi] and [phi + pi, phi + 2 pi], so one vectorised frustum sum
    (axisymmetric module) gives nu and a for the base and every perturbed coefficient vector.
    """
    if phi is None:                       # long-axis angle, unless the caller knows it
        x, y = c.points(n)
        phi = principal_axis_angle(polygon_moments(x, y)[3])
    t = phi + np.linspace(0.0, 2.0 * math.pi, n + 1)            # both halves, closed
    X = fourier_design(t, c.n_modes)
    p = c.coef.size
    h = 1e-3 * max(float(np.sqrt(np.diag(cov)).max()), 1e-6)
    coefs = c.coef[None, :] + np.vstack([np.zeros(p), h * np.eye(p)])
    r = coefs @ X.T                                              # (p+1, n+1)
    fv, fa = frustum_terms(r * np.cos(t - phi), r * np.sin(t - phi))
    half = n // 2
    V = math.pi / 3.0 * 0.5 * (np.abs(fv[:, :half].sum(1)) + np.abs(fv[:, half:].sum(1)))
    A = math.pi * 0.5 * (fa[:, :half].sum(1) + fa[:, half:].sum(1))
    a = np.sqrt(A / (4.0 * math.pi))
    nu = 3.0 * V / (4.0 * math.pi * a ** 3)
    Jn, Ja = (nu[1:] - nu[0]) / h, (a[1:] - a[0]) / h
    return float(math.sqrt(max(Jn @ cov @ Jn, 0.0))), float(math.sqrt(max(Ja @ cov @ Ja, 0.0)))


def _locate(img, guess_px, n_modes, min_snr, s: MeasureSettings = DEFAULT_SETTINGS) -> RingFit:
    """Cold start: coarse detection, first contour, hugging second contour."""
    H, W = img.shape
    found = coarse_find(img, guess_px, s)
    if found is None:
        return RingFit(None, "not_found")
    (cx, cy, hw, hh), bg, noise = found
    half = 1.3 * max(hw, hh) + 10.0
    c0, c1 = int(max(0, math.floor(cx - half))), int(min(W, math.ceil(cx + half) + 1))
    r0, r1 = int(max(0, math.floor(cy - half))), int(min(H, math.ceil(cy + half) + 1))
    roi = cv2.GaussianBlur(img[r0:r1, c0:c1].astype(np.float32), (0, 0), PRE_BLUR_PX)
    nb = noise * NOISE_BLUR_FACTOR
    rmin0, rmax0 = 0.55 * min(hw, hh) - 3.0, 1.25 * max(hw, hh) + 4.0
    c = ring_contour(roi, cx - c0, cy - r0, rmin0, rmax0, background=bg, noise=nb,
                     n_modes=s.first_pass_modes if n_modes is None else min(n_modes, s.first_pass_modes),
                     min_snr=min_snr, dr=1.0, n_rays=s.first_pass_rays,
                     interpolation=cv2.INTER_LINEAR)       # a first guess: bilinear is enough
    if c is None:
        return RingFit(None, "no_ring")
    # second pass about the contour's own centre, with a window hugging the first contour
    xs, ys = c.points(128)
    ccx, ccy = float(xs.mean()), float(ys.mean())
    rr = np.hypot(xs - ccx, ys - ccy)
    # the first contour about the new centre, on 128 angles, as the prior of the second pass
    t128 = np.arctan2(ys - ccy, xs - ccx)
    order = np.argsort(t128)
    t128, rr = t128[order], rr[order]
    K0 = c.n_modes
    X0 = fourier_design(t128, K0)
    prior = RingContour(cx=ccx, cy=ccy, coef=np.linalg.solve(X0.T @ X0, X0.T @ rr), theta=t128, r=rr,
                        residual_px=c.residual_px, n_rays=128, peak_contrast=c.peak_contrast, noise=nb)
    q = float((rr.max() - rr.min()) / (rr.max() + rr.min()))
    K = n_modes if n_modes is not None else adaptive_modes(q)
    trunc = q ** (K0 / 2 + 1) * float(rr.mean())          # what the first-pass prior may miss at the tips
    c2 = ring_contour(roi, ccx, ccy, 0.0, 0.0, background=bg, noise=nb, n_modes=K,
                      min_snr=min_snr, n_rays=int(np.clip(round(math.pi * float(rr.max())), 96, 720)),
                      prior=prior, half_window=s.second_pass_window_px + min(trunc, s.second_pass_window_max_extra_px))
    if c2 is None:
        return RingFit(None, "no_ring")
    return RingFit(c2, roi=roi, col0=c0, row0=r0, background_adu=bg, noise_adu=noise)


def _track(img, previous, n_modes, min_snr, s: MeasureSettings = DEFAULT_SETTINGS) -> RingFit:
    """Tracking: search +- s.track_half_window_px around the previous frame's contour (failure "lost")."""
    margin = s.track_margin_px
    H, W = img.shape
    pr = previous.ring_px
    xs, ys = pr.points(128)
    c0, c1 = int(max(0, math.floor(xs.min() - margin))), int(min(W, math.ceil(xs.max() + margin) + 1))
    r0, r1 = int(max(0, math.floor(ys.min() - margin))), int(min(H, math.ceil(ys.max() + margin) + 1))
    if c1 - c0 < 16 or r1 - r0 < 16:
        return RingFit(None, "lost")
    roi = cv2.GaussianBlur(img[r0:r1, c0:c1].astype(np.float32), (0, 0), PRE_BLUR_PX)
    bg, noise = previous.background_adu, previous.noise_adu
    prior = replace(pr, cx=pr.cx - c0, cy=pr.cy - r0)
    rr = np.hypot(xs - pr.cx, ys - pr.cy)
    K = adaptive_modes(float((rr.max() - rr.min()) / (rr.max() + rr.min()))) if n_modes is None else n_modes
    c = ring_contour(roi, 0.0, 0.0, 0.0, 0.0, background=bg, noise=noise * NOISE_BLUR_FACTOR, n_modes=K,
                     min_snr=min_snr, n_rays=pr.n_rays, prior=prior, half_window=s.track_half_window_px)
    if c is None or c.theta.size < s.track_min_ray_fraction * c.n_rays:
        return RingFit(None, "lost")
    return RingFit(c, roi=roi, col0=c0, row0=r0, background_adu=bg, noise_adu=noise)


def adaptive_modes(q: float, tol: float = 1e-4) -> int:
    """Fourier modes for a contour of polar elongation q: 2 ceil(ln tol / ln q), in [12, 40]."""
    if q <= 1e-3:
        return 12
    return int(np.clip(2 * math.ceil(math.log(tol) / math.log(min(q, 0.9))), 12, 40))


def measure(frame, pixel_size_um: float = 0.16, *, center_um: tuple[float, float] = (0.0, 0.0),
            n_modes: int | None = None, guess_px: tuple[float, float] | None = None,
            n_contour: int = 256, min_snr: float = 5.0,
            previous: "Measurement | None" = None, settings: MeasureSettings | None = None) -> Measurement:
    """Measure the (largest, or nearest to guess_px) vesicle ring in a 2-D frame.

    pixel_size_um: object-space pixel (um); center_um: lab (x, y) of the image centre;
    n_modes: Fourier modes K of the contour (4..40); None (default) adapts K to the elongation,
    K = 2 ceil(ln 1e-4 / ln q) within [12, 40], q = (r_max - r_min)/(r_max + r_min) of the first
    contour (an ellipse's polar harmonics decay as q^(k/2)); guess_px: (col, row) prior
    position, e.g. the last frame's; n_contour: points of the returned contour; previous: the
    last frame's ok Measurement, whose contour then seeds a search within
    settings.track_half_window_px (tracking: faster, docs/imaging.md "Speed"; falls back to the
    cold start when the ring is lost); settings: the MeasureSettings thresholds. Returns a
    Measurement with ok=False and flags saying why when no usable ring is found; bad input
    raises ValueError.
    """
    s = DEFAULT_SETTINGS if settings is None else settings
    check_pixel_size(pixel_size_um)
    if n_modes is not None and (isinstance(n_modes, bool) or not (isinstance(n_modes, (int, np.integer))
                                                                  and 4 <= n_modes <= 40)):
        raise ValueError(f"n_modes: must be an integer in [4, 40], got {show(n_modes)}")
    if isinstance(n_contour, bool) or not (isinstance(n_contour, (int, np.integer)) and 64 <= n_contour <= 100000):
        raise ValueError(f"n_contour: must be an integer in [64, 100000], got {show(n_contour)}")
    img = _as_image(frame)
    H, W = img.shape
    fit = None
    if previous is not None and previous.ok and previous.ring_px is not None:
        fit = _track(img, previous, n_modes, min_snr, s)          # fast path: the last contour as prior
    if fit is None or fit.ring is None:
        fit = _locate(img, guess_px, n_modes, min_snr, s)
    if fit.ring is None:
        return Measurement(flags=(fit.failure,))
    c, roi, c0, r0, bg, noise = fit.ring, fit.roi, fit.col0, fit.row0, fit.background_adu, fit.noise_adu
    xs, ys = c.points(n_contour)
    flags = []
    e = s.edge_margin_px
    if xs.min() + c0 < e or ys.min() + r0 < e or xs.max() + c0 > W - 1 - e or ys.max() + r0 > H - 1 - e:
        flags.append("touches_edge")
    frac = c.theta.size / c.n_rays
    if frac < s.incomplete_ray_fraction:
        flags.append("incomplete_ring")
    snr = c.peak_contrast / max(noise, 1e-9)
    if snr < min_snr:
        flags.append("low_snr")
    R = float(c.coef[0])
    if c.residual_px > s.rough_residual_fraction * R:
        flags.append("rough_contour")
    # interior should be darker than the ring: a filled blob is not a membrane ring
    f = s.filled_box_fraction
    inner = roi[int(round(c.cy - f * R)):int(round(c.cy + f * R)) + 1,
                int(round(c.cx - f * R)):int(round(c.cx + f * R)) + 1]
    if inner.size and fast_median(inner) - bg > s.filled_contrast_fraction * c.peak_contrast:
        flags.append("filled")
    p = pixel_size_um
    xs_px, ys_px = xs + c0, ys + r0
    X, Y = pixel_to_lab_um(xs_px, ys_px, (H, W), p, center_um)
    try:
        rev = revolve_contour(X, Y)
    except ValueError:
        return Measurement(flags=tuple(flags) + ("bad_contour",))
    lx, ly = float(X.max() - X.min()), float(Y.max() - Y.min())
    D = (lx - ly) / (lx + ly)
    xc, yc = rev.centroid
    # uncertainties
    n = c.theta.size
    L = 2.0 * math.pi * R
    n_eff = max(min(n, L / (2.0 * math.sqrt(math.pi) * PRE_BLUR_PX)), 1.0)
    sr = c.residual_px
    npar = c.coef.size
    s_xy = sr * math.sqrt(2.0 / n_eff) * p
    s_l = math.sqrt(2.0) * sr * math.sqrt(npar / n_eff) * p
    s_D = 2.0 * math.hypot(ly * s_l, lx * s_l) / (lx + ly) ** 2
    Xd = uniform_design(c.n_rays, c.n_modes)[1]
    Xd = Xd[np.isin(uniform_design(c.n_rays, 1)[0], c.theta)] if n < c.n_rays else Xd
    cov = sr ** 2 * np.linalg.inv(Xd.T @ Xd) * (n / n_eff)
    s_nu, s_a = _nu_a_sigma(c, cov, rev.axis_angle_rad)
    s_a *= p
    xpx, ypx = lab_to_pixel(xc, yc, (H, W), p, center_um)
    return Measurement(
        x_um=xc, y_um=yc, lx_um=lx, ly_um=ly, D=D, nu=rev.nu, a_um=rev.a,
        contour_um=np.column_stack([X, Y]), ok=not flags, flags=tuple(flags),
        sigma_x_um=s_xy, sigma_y_um=s_xy, sigma_lx_um=s_l, sigma_ly_um=s_l, sigma_D=s_D,
        sigma_nu=s_nu, sigma_a_um=s_a, x_px=xpx, y_px=ypx,
        axis_angle_deg=math.degrees(rev.axis_angle_rad) % 180.0, residual_um=sr * p, snr=snr,
        n_rays=n, background_adu=bg, noise_adu=noise, ring_px=replace(c, cx=c.cx + c0, cy=c.cy + r0))
