"""analyze_stack: track one vesicle through a stack and measure it in every frame.

The vesicle is the largest ring in the first frame; later frames are searched around the last
good contour (measure's ``previous``: tracking), falling back to a cold start seeded by the last
good position (``guess_px``), so a neighbour does not steal the track.
Columns: frame, t_s (if the file has a frame interval), x, y (um from the image's top-left
corner, as Fiji reads positions), x_um, y_um (the trap camera's lab coordinates: image centre
= 0, x along columns, y along rows), lx_um, ly_um, D, nu, a_um, ok, flags, the sigma_* uncertainties,
x_px, y_px (top-left pixel centre = 0), axis_angle_deg, residual_um, snr, n_rays, page.
``frame`` is the frame's number in the file and ``page`` the TIFF page it was read from; a
frame whose page could not be read keeps its place as a row with ok = False and the flag
``unreadable_page`` (so later frames keep their numbers and times).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterable

import numpy as np
import pandas as pd

from ..config import show
from ..image_coordinates import image_um_to_pixel, lab_to_pixel
from .contour import RingContour, fourier_design
from .detect import detect_field, detect_vesicles
from .measure import Measurement, MeasureSettings, check_pixel_size, coarse_find, measure
from .stack import StackMeta, read_stack

COLUMNS = ["frame", "x", "y", "x_um", "y_um", "lx_um", "ly_um", "D", "nu", "a_um", "ok", "flags",
           "sigma_x_um", "sigma_y_um", "sigma_lx_um", "sigma_ly_um", "sigma_D", "sigma_nu",
           "sigma_a_um", "x_px", "y_px", "axis_angle_deg", "residual_um", "snr", "n_rays", "page"]

# tracking a vesicle of a crowded field (analyze_stack's at_um): the track holds while the rays
# that see the ring are as many as measure's incomplete_ring flag allows
FIELD_TRACK_SETTINGS = MeasureSettings(track_min_ray_fraction=MeasureSettings().incomplete_ray_fraction)


def analyze_frames(frames: np.ndarray, pixel_size_um: float, *, n_modes: int | None = None,
                   progress: Callable[[Iterable], Iterable] | None = None,
                   guess_px: tuple[float, float] | None = None, seed: Measurement | None = None,
                   contours: list | None = None) -> pd.DataFrame:
    """Measure one tracked vesicle in every frame of an (n, H, W) array; one row per frame.

    guess_px: (col, row) of the vesicle to follow in the first frame (default: the largest ring);
    seed: a Measurement whose contour the first frame's search starts from (field_seed); then
    a frame's track is kept while 70 % of its rays (not 90 %) find the ring, since a touching
    neighbour takes the rest, and the cold start's coarse blob would merge the two.
    contours: a list to which each row's smoothed contour is appended ((n, 2) col, row pixels;
    empty when nothing was measured)."""
    settings = None if seed is None else FIELD_TRACK_SETTINGS
    frames = np.asarray(frames)
    if frames.ndim == 2:
        frames = frames[None]
    if frames.ndim != 3 or frames.shape[0] == 0:
        raise ValueError(f"frames: must be an (n, H, W) array with n >= 1, got shape {frames.shape}")
    rows, guess, last = [], guess_px, seed
    it = range(frames.shape[0])
    for i in (progress(it) if progress else it):
        m = measure(frames[i], pixel_size_um, n_modes=n_modes, guess_px=guess, previous=last, settings=settings)
        if m.ok:
            guess, last = (m.x_px, m.y_px), m
        d = m.as_dict()
        d["frame"] = d["page"] = i
        d["x"], d["y"] = ((m.x_px + 0.5) * pixel_size_um, (m.y_px + 0.5) * pixel_size_um)   # Fiji: um from the corner
        if contours is not None:
            col, row = lab_to_pixel(m.contour_um[:, 0], m.contour_um[:, 1], frames.shape[1:], pixel_size_um)
            contours.append(np.column_stack([col, row]))
        rows.append(d)
    return pd.DataFrame(rows, columns=COLUMNS)


def field_seed(frame: np.ndarray, pixel_size_um: float, at_px: tuple[float, float]) -> Measurement | None:
    """The ring of a field that holds ``at_px`` (col, row), found by detect_field, as a Measurement
    whose contour seeds measure's tracking (``previous``): in a crowded field the cold start's
    coarse blob merges touching vesicles, the seeded search stays on this ring's own membrane.
    None when no ring holds the point."""
    res = detect_field(frame, pixel_size_um)
    if not len(res.vesicles):
        return None
    v = res.vesicles
    d = np.hypot(v["x_px"].to_numpy() - at_px[0], v["y_px"].to_numpy() - at_px[1])
    i = int(np.argmin(d))
    if d[i] > v["r_px"].iloc[i]:
        return None
    cx, cy = float(v["x_px"].iloc[i]), float(v["y_px"].iloc[i])
    pts = res.contours_px[i]
    th = np.arctan2(pts[:, 1] - cy, pts[:, 0] - cx)
    r = np.hypot(pts[:, 0] - cx, pts[:, 1] - cy)
    coef = np.linalg.lstsq(fourier_design(th, 8), r, rcond=None)[0]
    found = coarse_find(np.asarray(frame, dtype=np.float32), at_px)
    if found is None:
        return None
    _, bg, noise = found
    ring = RingContour(cx=cx, cy=cy, coef=coef, theta=th, r=r, residual_px=0.0,
                       n_rays=int(np.clip(round(math.pi * float(coef[0])), 96, 720)),
                       peak_contrast=float(v["contrast"].iloc[i]), noise=noise)
    return Measurement(ok=True, ring_px=ring, background_adu=bg, noise_adu=noise)


def count_rings(frame: np.ndarray, pixel_size_um: float) -> int | None:
    """How many vesicles detect_vesicles finds in a frame (None: the field detector cannot search it)."""
    import cv2
    try:
        return len(detect_vesicles(frame, pixel_size_um))
    except (ValueError, cv2.error):
        return None


def analyze_stack(path, pixel_size_um: float | None = None, *, channel: int | None = None,
                  n_modes: int | None = None, progress: Callable[[Iterable], Iterable] | None = None,
                  at_um: tuple[float, float] | None = None, contours: list | None = None) -> pd.DataFrame:
    """Read a stack (read_stack) and measure the tracked vesicle in every frame.

    pixel_size_um overrides the file's metadata; it is required when the file has none.
    at_um: (x, y) in um from the image's top-left corner (as Fiji shows positions, and as the
    ``x``, ``y`` columns of ``stokestrap detect``): follow the vesicle there instead of the
    largest ring; ValueError naming at_um when the first ring measured is not there.
    The returned DataFrame carries ``attrs``: path, pixel_size_um, n_frames, warnings,
    missing_frames and rings_in_first_frame (the vesicles detect_vesicles finds in the first
    frame: more than one means a field, of which one vesicle is followed).
    """
    if isinstance(path, np.ndarray):
        frames, meta = path, StackMeta(path="<array>", pixel_size_um=None, axes="", shape=path.shape,
                                       channel=None, n_channels=1, kind="array")
    else:
        frames, meta = read_stack(path, channel=channel)
    px = pixel_size_um if pixel_size_um is not None else meta.pixel_size_um
    if px is None:
        raise ValueError("pixel_size_um: not in the file's metadata; pass it (e.g. --pixel-size 0.16)")
    check_pixel_size(px)
    px = float(px)
    guess = None
    if at_um is not None:
        try:
            ax, ay = (float(v) for v in at_um)
        except (TypeError, ValueError):
            raise ValueError(f"at_um: must be a pair (x, y) of numbers in um, got {show(at_um)}") from None
        H, W = frames.shape[-2:]
        if not (math.isfinite(ax) and math.isfinite(ay) and 0 <= ax <= W * px and 0 <= ay <= H * px):
            raise ValueError(f"at_um: ({ax:g}, {ay:g}) um is outside the image (0..{W * px:.4g}, 0..{H * px:.4g} um "
                             "from its top-left corner)")
        guess = tuple(float(v) for v in image_um_to_pixel(ax, ay, px))
    first_frame = frames[0] if frames.ndim == 3 else frames
    rings = count_rings(first_frame, px)
    seed = field_seed(first_frame, px, guess) if guess is not None and rings and rings > 1 else None
    rows_contours: list = []
    table = analyze_frames(frames, px, n_modes=n_modes, progress=progress, guess_px=guess, seed=seed,
                           contours=rows_contours)
    if guess is not None:
        first = table[np.isfinite(table["x_px"].to_numpy(dtype=float))]
        if len(first):
            r = first.iloc[0]
            if math.hypot(r.x_px - guess[0], r.y_px - guess[1]) * px > max(r.a_um, 2.0):
                raise ValueError(f"at_um: no vesicle at ({ax:g}, {ay:g}) um; the nearest ring measured is centred "
                                 f"at ({r.x:.4g}, {r.y:.4g}) um (from the top-left "
                                 f"corner; stokestrap detect lists them all)")
    if len(meta.frame_numbers) == len(table):     # the file's own numbering (a damaged page leaves a gap)
        table["frame"] = np.asarray(meta.frame_numbers, dtype=table["frame"].dtype)
        table["page"] = np.asarray(meta.pages, dtype=table["page"].dtype)
    if meta.missing_frames:
        gap = pd.DataFrame([{**Measurement(flags=("unreadable_page",)).as_dict(), "frame": f, "page": pg}
                            for f, pg in zip(meta.missing_frames, meta.missing_pages)], columns=COLUMNS)
        table = pd.concat([table, gap.astype(table.dtypes.to_dict())], ignore_index=True)
        rows_contours += [np.empty((0, 2))] * len(gap)
        order = table["frame"].to_numpy().argsort(kind="stable")
        table = table.iloc[order].reset_index(drop=True)
        rows_contours = [rows_contours[i] for i in order]
    if meta.frame_interval_s and not meta.flattened:
        table.insert(1, "t_s", table["frame"] * meta.frame_interval_s)
    table.attrs.update(path=meta.path, pixel_size_um=float(px), n_frames=len(table),
                       warnings=list(meta.warnings), missing_frames=list(meta.missing_frames),
                       rings_in_first_frame=rings)
    if contours is not None:
        contours.extend(rows_contours)
    return table
