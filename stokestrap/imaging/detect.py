"""detect_vesicles: every giant vesicle (membrane ring) in a fluorescence field.

The thresholds below are the defaults of ``DetectorSettings`` (every one a field, documented
there and in docs/imaging.md); ``detect_field(..., settings=DetectorSettings(...))`` changes them.

1. Membrane mask: the image, smoothed (1 px), is compared with its local mean (Gaussian of
   1.5 um); pixels brighter than the local mean by 3 noise sigma and 12 % of the bright level
   over the background (erosion + blur of 3 um) are membrane; a 3x3 closing seals one-pixel gaps.
2. Vesicle interiors: connected regions (4-connected) of non-membrane enclosed by membrane.
   Touching vesicles share a membrane but keep separate interiors. Kept when the equivalent
   radius is within [min_radius_um, max_radius_um], the region is convex (solidity >= 0.90),
   fills >= 45 % of its enclosing circle and does not touch the image border (a cut vesicle
   cannot be measured); the gaps between touching vesicles are concave and drop out.
3. Each kept interior is refined by the ring contour (contour.ring_contour, 8 Fourier modes)
   on rays from its centroid, taking the innermost bright ridge of each ray (the vesicle's own
   membrane before a touching neighbour's), then again within +-3 px of that contour: subpixel
   centre, radius, lx, ly, D, and nu, a from the solid of revolution. Rings that are bright only
   in part (phase-separated or tilted membranes) enclose no interior; circles of the Hough
   gradient transform (cv2.HOUGH_GRADIENT_ALT) not already found are refined the same way
   (4 modes) when >= 50 % of the rays see the ring (``coverage``; ok needs >= 80 %), the ring is
   nearly round (modes k >= 2 below 8 % of R), at least 30 % as bright as the field's
   interior-found rings, and the circle neither holds another vesicle's centre nor is centred
   inside one. A filled bright disc is rejected. in_focus: ring contrast >= 35 % of the field's
   median and ring FWHM <= 2x the median.
4. Bright lipid aggregates: components brighter than 85 % of the field's 99.9th percentile
   whose inscribed radius is >= max(0.6 um, 2 px) (a membrane line is thinner), that are
   compact (area >= 30 % of the disc on their longest side) and have no hole (a small bright
   ring is a vesicle). Tethers: membrane
   components left over after removing rings and aggregates whose minimal rotated rectangle
   is >= 5 um long and <= 8 px wide (straight; the arc of a vesicle cut by the border is wider).
Coordinates: x_um, y_um as in measure (the trap camera's lab coordinates: x = columns, y = rows,
um, image centre at ``center_um``); x, y in um from the image's top-left corner as Fiji reads
them (image_coordinates.pixel_to_image_um); x_px, y_px from the top-left pixel centre.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import pandas as pd

from ..config import show
from ..image_coordinates import lab_to_pixel, pixel_to_image_um, pixel_to_lab_um
from .axisymmetric import revolve_contour
from .contour import ring_contour
from .measure import MAX_PIXEL_SIZE_UM, _as_image, check_pixel_size

@dataclass(frozen=True)
class DetectorSettings:
    """Every threshold of detect_field (lengths in um or px as named; fractions dimensionless).

    Defaults are the values tuned on the confocal and phase-separated fields of docs/imaging.md.
    """

    # 1. membrane mask
    smoothing_px: float = 1.0                  # Gaussian pre-blur of the image
    background_erosion_um: float = 3.0         # erosion window of the background (then blurred by half of it)
    local_mean_um: float = 1.5                 # Gaussian sigma of the local mean ...
    local_mean_min_px: float = 2.0             # ... at least this many pixels
    membrane_sigmas: float = 3.0               # membrane: brighter than the local mean by this many noise sigma
    bright_percentile: float = 99.5            # the field's bright level: this percentile above background ...
    membrane_bright_fraction: float = 0.12     # ... and membrane brighter than this fraction of it
    closing_px: int = 3                        # square closing that seals one-pixel gaps
    # 2. vesicle interiors (enclosed non-membrane regions)
    interior_radius_slack: float = 0.7         # equivalent radius at least this x min_radius (the ring lies outside)
    solidity_min: float = 0.90                 # interior area / convex hull area
    enclosing_fill_min: float = 0.45           # interior area / minimal enclosing circle (an ellipse of b/a 0.45)
    # 3. ring contour about an interior
    interior_ray_inner: float = 0.6            # rays from 0.6 r_eq ...
    interior_ray_outer: float = 1.4            # ... to 1.4 r_eq + interior_ray_margin_px
    interior_ray_margin_px: float = 4.0
    interior_modes: int = 8                    # Fourier modes of the contour
    interior_min_coverage: float = 0.6         # fraction of rays that see the ring
    ring_min_snr: float = 3.0                  # ray peak above background, in noise sigma
    ring_half_window_px: float = 3.0           # second pass: rays within +- this of the first contour
    ring_crop_margin_px: float = 8.0           # crop beyond the outer ray radius
    filled_box_fraction: float = 0.4           # a filled disc: the box of +- 0.4 R about the centre ...
    filled_contrast_fraction: float = 0.6      # ... brighter than 0.6 x the ring contrast above background
    ok_max_residual_fraction: float = 0.05     # ok: ray residual below 0.05 R ...
    ok_min_coverage: float = 0.8               # ... and at least 80 % of the rays on the ring
    # 4. partly bright rings: Hough-gradient circles (cv2.HOUGH_GRADIENT_ALT)
    hough_scale_percentile: float = 99.7       # the 8-bit image for the transform saturates at this percentile
    hough_dp: float = 1.5                      # accumulator resolution (cv2 dp)
    hough_edge_threshold: float = 150.0        # Canny upper threshold (cv2 param1)
    hough_circle_quality: float = 0.6          # circle perfectness (cv2 param2)
    hough_ray_inner: float = 0.7               # rays from 0.7 r ...
    hough_ray_outer: float = 1.3               # ... to 1.3 r + hough_ray_margin_px
    hough_ray_margin_px: float = 3.0
    hough_modes: int = 4
    hough_min_coverage: float = 0.5
    hough_radius_tolerance: float = 0.25       # fitted radius within 25 % of the circle's
    hough_max_residual_fraction: float = 0.05  # ray residual below 0.05 R
    hough_min_relative_contrast: float = 0.3   # ring contrast at least 0.3 x the median of interior-found rings ...
    hough_reference_min_rings: int = 3         # ... when at least this many were found (else no contrast test)
    hough_max_shape_modes: float = 0.08        # nearly round: |modes k >= 2| below 0.08 R
    hough_min_radius_px: int = 3               # smallest circle (and centre spacing) searched
    same_ring_distance: float = 0.5            # centres closer than 0.5 x the larger radius: one ring
    # classification
    in_focus_min_contrast: float = 0.35        # in focus: contrast >= 0.35 x the field's median ...
    in_focus_max_width: float = 2.0            # ... and ring FWHM <= 2 x the median
    touching_gap_um: float = 1.5               # rings closer than this touch
    # 5. aggregates and tethers
    aggregate_percentile: float = 99.9         # bright blobs: above 0.85 x this percentile ...
    aggregate_fraction: float = 0.85
    aggregate_min_inscribed_um: float = 0.6    # ... inscribed radius >= max(0.6 um, 2 px) (a membrane line is thinner)
    aggregate_min_inscribed_px: float = 2.0
    aggregate_min_compactness: float = 0.3     # area >= 0.3 x the disc on the longest side
    tether_ring_band_um: float = 1.2           # rings are masked out within this half-width ...
    tether_aggregate_guard_px: int = 5         # ... and aggregates dilated by this square
    tether_min_length_um: float = 5.0          # tethers: at least this long ...
    tether_max_width_px: float = 8.0           # ... and at most this wide (an arc is wider)


VESICLE_COLUMNS = ["x", "y", "x_um", "y_um", "a_um", "radius_um", "lx_um", "ly_um", "D", "nu", "x_px", "y_px",
                   "r_px", "contrast", "ring_width_um", "coverage", "residual_um", "in_focus", "touching", "ok"]


@dataclass
class FieldResult:
    """Everything detect_field found: vesicles (DataFrame), their contours (px), aggregates, tethers."""

    vesicles: pd.DataFrame
    contours_px: list[np.ndarray]                 # (n, 2) col, row per vesicle row
    aggregates: pd.DataFrame                      # x_um, y_um, radius_um, x_px, y_px, r_px
    membrane_mask: np.ndarray = field(repr=False)
    tether_mask: np.ndarray = field(repr=False)
    pixel_size_um: float = 0.24


def _odd(n: float) -> int:
    k = max(3, int(round(n)))
    return k if k % 2 else k + 1


def _ring_width(prof_img, cx, cy, r, dr=0.5) -> float:
    """FWHM (px) of the angle-averaged radial profile around (cx, cy) near radius r."""
    rr = np.arange(max(r - 8.0, 1.0), r + 8.0, dr)
    th = np.linspace(0, 2 * math.pi, 90, endpoint=False)
    mx = (cx + np.cos(th)[:, None] * rr).astype(np.float32)
    my = (cy + np.sin(th)[:, None] * rr).astype(np.float32)
    p = cv2.remap(prof_img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT).mean(axis=0)
    p = p - min(p[0], p[-1])
    half = 0.5 * p.max()
    above = np.nonzero(p >= half)[0]
    return float((above[-1] - above[0] + 1) * dr) if above.size else float("nan")


def _refine(sm, bg, noise, cx, cy, r_lo, r_hi, n_modes, min_cover, p, rmin_px, rmax_px, center_um,
            s: DetectorSettings):
    """Ring contour about a candidate centre, rays r_lo..r_hi (px); the table row and contour (px), or None."""
    H, W = sm.shape
    half = r_hi + s.ring_crop_margin_px
    c0, c1 = int(max(0, cx - half)), int(min(W, cx + half + 1))
    r0, r1 = int(max(0, cy - half)), int(min(H, cy + half + 1))
    crop = sm[r0:r1, c0:c1]
    bgl = float(np.median(bg[r0:r1, c0:c1]))
    ring = ring_contour(crop, cx - c0, cy - r0, r_lo, r_hi, background=bgl, noise=noise,
                        n_modes=n_modes, min_snr=s.ring_min_snr, pick="first")
    if ring is None:
        return None
    # second pass: rays only about the first contour (a touching neighbour stays out)
    ring = ring_contour(crop, 0, 0, 0, 0, background=bgl, noise=noise, n_modes=n_modes, min_snr=s.ring_min_snr,
                        prior=ring, half_window=s.ring_half_window_px, pick="first")
    if ring is None:
        return None
    R = float(ring.coef[0])
    cover = ring.theta.size / ring.n_rays
    if not (rmin_px <= R <= rmax_px) or cover < min_cover:
        return None
    # a filled bright disc is not a membrane ring
    f = s.filled_box_fraction
    inner = crop[int(max(0, ring.cy - f * R)):int(ring.cy + f * R) + 1,
                 int(max(0, ring.cx - f * R)):int(ring.cx + f * R) + 1]
    if inner.size and float(np.median(inner)) - bgl > s.filled_contrast_fraction * ring.peak_contrast:
        return None
    xs, ys = ring.points(256)
    xs, ys = xs + c0, ys + r0
    if xs.min() < 0 or ys.min() < 0 or xs.max() > W - 1 or ys.max() > H - 1:
        return None
    X, Y = pixel_to_lab_um(xs, ys, (H, W), p, center_um)
    try:
        rev = revolve_contour(X, Y)
    except ValueError:
        return None
    lx, ly = float(np.ptp(X)), float(np.ptp(Y))
    xc, yc = rev.centroid
    xpx, ypx = lab_to_pixel(xc, yc, (H, W), p, center_um)
    x_img, y_img = pixel_to_image_um(xpx, ypx, p)
    row = dict(x=float(x_img), y=float(y_img), x_um=xc, y_um=yc, a_um=rev.a, radius_um=R * p, lx_um=lx, ly_um=ly,
               D=(lx - ly) / (lx + ly), nu=rev.nu, x_px=xpx, y_px=ypx, r_px=R,
               contrast=ring.peak_contrast, ring_width_um=_ring_width(sm, xpx, ypx, R) * p,
               coverage=cover, residual_um=ring.residual_px * p, in_focus=True, touching=False,
               ok=bool(ring.residual_px < s.ok_max_residual_fraction * R and cover >= s.ok_min_coverage),
               shape_modes=float(np.linalg.norm(ring.coef[3:])))
    return row, np.column_stack([xs, ys])


def detect_field(frame, pixel_size_um: float = 0.24, *, min_radius_um: float = 1.5,
                 max_radius_um: float = 30.0, center_um: tuple[float, float] = (0.0, 0.0),
                 settings: DetectorSettings | None = None) -> FieldResult:
    """Vesicles, aggregates and tethers of one field (see the module docstring and DetectorSettings)."""
    s = DetectorSettings() if settings is None else settings
    check_pixel_size(pixel_size_um)
    for name, r in (("min_radius_um", min_radius_um), ("max_radius_um", max_radius_um)):
        if (isinstance(r, bool) or not isinstance(r, (int, float, np.integer, np.floating))
                or not (math.isfinite(r) and 0 < r <= MAX_PIXEL_SIZE_UM)):
            raise ValueError(f"{name}: must be a finite number in (0, {MAX_PIXEL_SIZE_UM:g}] um, got {show(r)}")
    if not min_radius_um < max_radius_um:
        raise ValueError(f"min_radius_um, max_radius_um: need 0 < min < max, got {min_radius_um}, {max_radius_um}")
    img = _as_image(frame).astype(np.float32)
    H, W = img.shape
    p = float(pixel_size_um)
    k_bg = _odd(s.background_erosion_um / p)
    bg = cv2.GaussianBlur(cv2.erode(img, np.ones((k_bg, k_bg), np.uint8)), (0, 0), k_bg / 2.0)
    sm = cv2.GaussianBlur(img, (0, 0), s.smoothing_px)
    hp = sm - bg
    loc = cv2.GaussianBlur(sm, (0, 0), max(s.local_mean_um / p, s.local_mean_min_px))
    d = (sm - loc)[::2, ::2]
    noise = max(1.4826 * float(np.median(np.abs(d - np.median(d)))), 1e-3)    # MAD -> sigma, on every 2nd pixel
    bright = float(np.percentile(hp, s.bright_percentile))
    mem = ((sm > loc + s.membrane_sigmas * noise) & (hp > s.membrane_bright_fraction * bright)).astype(np.uint8)
    mem = cv2.morphologyEx(mem, cv2.MORPH_CLOSE, np.ones((s.closing_px, s.closing_px), np.uint8))
    n, lab, st, cen = cv2.connectedComponentsWithStats((1 - mem).astype(np.uint8), connectivity=4)
    rmin_px, rmax_px = min_radius_um / p, max_radius_um / p
    rows, contours = [], []
    for i in range(1, n):
        x, y, w, h, area = st[i]
        if x == 0 or y == 0 or x + w >= W or y + h >= H:
            continue
        r_eq = math.sqrt(area / math.pi)
        if not (s.interior_radius_slack * rmin_px <= r_eq <= rmax_px):
            continue
        comp = (lab[y:y + h, x:x + w] == i).astype(np.uint8)
        cs, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not cs:
            continue
        cmax = max(cs, key=cv2.contourArea)
        hull_area = cv2.contourArea(cv2.convexHull(cmax))
        perim = cv2.arcLength(cmax, True)
        filled = cv2.contourArea(cmax) + 0.5 * perim          # pixel-centre contour -> pixel area
        if hull_area <= 0 or filled / (hull_area + 0.5 * perim) < s.solidity_min:
            continue
        (_, _), r_enc = cv2.minEnclosingCircle(cmax)
        if filled / (math.pi * (r_enc + 0.5) ** 2) < s.enclosing_fill_min:
            continue
        cx, cy = cen[i]
        got = _refine(sm, bg, noise, cx, cy, s.interior_ray_inner * r_eq,
                      s.interior_ray_outer * r_eq + s.interior_ray_margin_px, s.interior_modes,
                      s.interior_min_coverage, p, rmin_px, rmax_px, center_um, s)
        if got is not None:
            rows.append(got[0])
            contours.append(got[1])
    # second source: circles of the Hough gradient transform, for rings only partly bright
    # (phase-separated or half out of focus membranes) that enclose no interior in the mask
    hi = float(np.percentile(sm, s.hough_scale_percentile))
    s8 = np.clip(sm / max(hi, 1e-6) * 255.0, 0, 255).astype(np.uint8)
    circles = cv2.HoughCircles(s8, cv2.HOUGH_GRADIENT_ALT, dp=s.hough_dp,
                               minDist=max(rmin_px, float(s.hough_min_radius_px)), param1=s.hough_edge_threshold,
                               param2=s.hough_circle_quality, minRadius=max(int(rmin_px), s.hough_min_radius_px),
                               maxRadius=int(rmax_px) + 1)
    ref_contrast = (float(np.median([r_["contrast"] for r_ in rows])) if len(rows) >= s.hough_reference_min_rings
                    else 0.0)
    for hx, hy, hr in ([] if circles is None else circles[0]):
        if hx - hr < 1 or hy - hr < 1 or hx + hr > W - 2 or hy + hr > H - 2:
            continue
        if any(math.hypot(hx - r_["x_px"], hy - r_["y_px"]) < s.same_ring_distance * max(hr, r_["r_px"])
               for r_ in rows):
            continue
        got = _refine(sm, bg, noise, hx, hy, s.hough_ray_inner * hr, s.hough_ray_outer * hr + s.hough_ray_margin_px,
                      s.hough_modes, s.hough_min_coverage, p, rmin_px, rmax_px, center_um, s)
        if (got is None or abs(got[0]["r_px"] / hr - 1.0) > s.hough_radius_tolerance
                or got[0]["residual_um"] > s.hough_max_residual_fraction * got[0]["radius_um"]):
            continue
        g = got[0]
        if (g["contrast"] < s.hough_min_relative_contrast * ref_contrast
                or g["shape_modes"] > s.hough_max_shape_modes * g["r_px"]):
            continue
        # vesicles do not overlap: a circle holding another vesicle's centre, or centred inside one, is spurious
        if any(math.hypot(g["x_px"] - r_["x_px"], g["y_px"] - r_["y_px"]) < max(g["r_px"], r_["r_px"]) for r_ in rows):
            continue
        rows.append(g)
        contours.append(got[1])
    ves = pd.DataFrame(rows, columns=VESICLE_COLUMNS)
    if len(ves):
        # duplicates (an interior split by a tether gives two candidates on one ring): keep the larger
        order = np.argsort(-ves["r_px"].to_numpy())
        keep = []
        for i in order:
            ok = True
            for j in keep:
                dd = math.hypot(ves.x_px[i] - ves.x_px[j], ves.y_px[i] - ves.y_px[j])
                if dd < s.same_ring_distance * max(ves.r_px[i], ves.r_px[j]):
                    ok = False
                    break
            if ok:
                keep.append(i)
        keep = sorted(keep)
        ves = ves.iloc[keep].reset_index(drop=True)
        contours = [contours[i] for i in keep]
        med_c = float(np.median(ves["contrast"]))
        med_w = float(np.nanmedian(ves["ring_width_um"]))
        ves["in_focus"] = ((ves["contrast"] >= s.in_focus_min_contrast * med_c)
                           & (ves["ring_width_um"] <= s.in_focus_max_width * med_w))
        xy, r = ves[["x_px", "y_px"]].to_numpy(), ves["r_px"].to_numpy()
        dist = np.hypot(*(xy[:, None, :] - xy[None, :, :]).transpose(2, 0, 1))
        gap = dist - r[:, None] - r[None, :]
        np.fill_diagonal(gap, np.inf)
        ves["touching"] = (gap < s.touching_gap_um / p).any(axis=1)
    # aggregates: thick, very bright blobs
    ref = float(np.percentile(hp, s.aggregate_percentile))
    bmask = (hp > s.aggregate_fraction * ref).astype(np.uint8)
    dist_t = cv2.distanceTransform(bmask, cv2.DIST_L2, 3)
    nb, blab, bst, bcen = cv2.connectedComponentsWithStats(bmask, connectivity=8)
    aggs = []
    agg_mask = np.zeros_like(mem)
    for i in range(1, nb):
        x, y, w, h, area = bst[i]
        sub = blab[y:y + h, x:x + w] == i
        inscribed = float(dist_t[y:y + h, x:x + w][sub].max())
        if (inscribed < max(s.aggregate_min_inscribed_um / p, s.aggregate_min_inscribed_px)
                or area < s.aggregate_min_compactness * math.pi * (0.5 * max(w, h)) ** 2):
            continue
        _, hier = cv2.findContours(sub.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_SIMPLE)
        if hier is not None and (hier[0][:, 3] >= 0).any():       # has a hole: a small ring
            continue
        cxa, cya = bcen[i]
        x_um, y_um = pixel_to_lab_um(cxa, cya, (H, W), p, center_um)
        aggs.append(dict(x=(cxa + 0.5) * p, y=(cya + 0.5) * p, x_um=x_um, y_um=y_um, radius_um=math.sqrt(area / math.pi) * p, x_px=cxa, y_px=cya,
                         r_px=math.sqrt(area / math.pi)))
        agg_mask[y:y + h, x:x + w][sub] = 1
    aggregates = pd.DataFrame(aggs, columns=["x", "y", "x_um", "y_um", "radius_um", "x_px", "y_px", "r_px"])
    # tethers: thin, long membrane pieces away from the rings and aggregates
    rest = mem.copy()
    band = np.zeros_like(mem)
    for c in contours:
        cv2.polylines(band, [np.round(c).astype(np.int32)], True, 1,
                      thickness=max(3, int(round(s.tether_ring_band_um / p)) * 2 + 1))
    rest[band > 0] = 0
    guard = s.tether_aggregate_guard_px
    rest[cv2.dilate(agg_mask, np.ones((guard, guard), np.uint8)) > 0] = 0
    nt, tlab, tst, _ = cv2.connectedComponentsWithStats(rest, connectivity=8)
    teth = np.zeros_like(mem)
    for i in range(1, nt):
        x, y, w, h, area = tst[i]
        if math.hypot(w, h) * p < s.tether_min_length_um:
            continue
        sub = (tlab[y:y + h, x:x + w] == i).astype(np.uint8)
        (_, _), (rw, rh), _ = cv2.minAreaRect(cv2.findNonZero(sub))
        if max(rw, rh) * p >= s.tether_min_length_um and min(rw, rh) <= s.tether_max_width_px:   # long and straight
            teth[y:y + h, x:x + w][sub > 0] = 1
    return FieldResult(vesicles=ves, contours_px=contours, aggregates=aggregates, membrane_mask=mem,
                       tether_mask=teth, pixel_size_um=p)


def detect_vesicles(frame, pixel_size_um: float = 0.24, *, min_radius_um: float = 1.5,
                    max_radius_um: float = 30.0, center_um: tuple[float, float] = (0.0, 0.0),
                    settings: DetectorSettings | None = None) -> pd.DataFrame:
    """Every vesicle ring in a field: DataFrame with x, y (um from the top-left corner, Fiji), x_um, y_um, a_um, radius_um, lx_um, ly_um,
    D, nu, x_px, y_px, r_px, contrast, ring_width_um, residual_um, in_focus, touching, ok.

    ``attrs``: n_aggregates, tether_px (membrane pixels classified as tethers), pixel_size_um.
    For the contours, aggregates and masks (overlays) use detect_field; settings: DetectorSettings.
    """
    res = detect_field(frame, pixel_size_um, min_radius_um=min_radius_um, max_radius_um=max_radius_um,
                       center_um=center_um, settings=settings)
    out = res.vesicles
    out.attrs.update(n_aggregates=len(res.aggregates), tether_px=int(res.tether_mask.sum()),
                     pixel_size_um=res.pixel_size_um)
    return out
