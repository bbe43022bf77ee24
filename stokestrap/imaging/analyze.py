"""analyze_stack: track one vesicle through a stack and measure it in every frame.

The vesicle is the largest ring in the first frame; later frames are searched around the last
good contour (measure's ``previous``: tracking), falling back to a cold start seeded by the last
good position (``guess_px``), so a neighbour does not steal the track.
Columns: frame, t_s (if the file has a frame interval), x_um, y_um (image centre = 0, x along
columns, y along rows), lx_um, ly_um, D, nu, a_um, ok, flags, the sigma_* uncertainties,
x_px, y_px (top-left pixel centre = 0), axis_angle_deg, residual_um, snr, n_rays, page.
``frame`` is the frame's number in the file and ``page`` the TIFF page it was read from; a
frame whose page could not be read keeps its place as a row with ok = False and the flag
``unreadable_page`` (so later frames keep their numbers and times).
"""
from __future__ import annotations

from collections.abc import Callable, Iterable

import numpy as np
import pandas as pd

from .measure import Measurement, check_pixel_size, measure
from .stack import StackMeta, read_stack

COLUMNS = ["frame", "x_um", "y_um", "lx_um", "ly_um", "D", "nu", "a_um", "ok", "flags",
           "sigma_x_um", "sigma_y_um", "sigma_lx_um", "sigma_ly_um", "sigma_D", "sigma_nu",
           "sigma_a_um", "x_px", "y_px", "axis_angle_deg", "residual_um", "snr", "n_rays", "page"]


def analyze_frames(frames: np.ndarray, pixel_size_um: float, *, n_modes: int | None = None,
                   progress: Callable[[Iterable], Iterable] | None = None) -> pd.DataFrame:
    """Measure one tracked vesicle in every frame of an (n, H, W) array; one row per frame."""
    frames = np.asarray(frames)
    if frames.ndim == 2:
        frames = frames[None]
    if frames.ndim != 3 or frames.shape[0] == 0:
        raise ValueError(f"frames: must be an (n, H, W) array with n >= 1, got shape {frames.shape}")
    rows, guess, last = [], None, None
    it = range(frames.shape[0])
    for i in (progress(it) if progress else it):
        m = measure(frames[i], pixel_size_um, n_modes=n_modes, guess_px=guess, previous=last)
        if m.ok:
            guess, last = (m.x_px, m.y_px), m
        d = m.as_dict()
        d["frame"] = d["page"] = i
        rows.append(d)
    return pd.DataFrame(rows, columns=COLUMNS)


def analyze_stack(path, pixel_size_um: float | None = None, *, channel: int | None = None,
                  n_modes: int | None = None, progress: Callable[[Iterable], Iterable] | None = None) -> pd.DataFrame:
    """Read a stack (read_stack) and measure the tracked vesicle in every frame.

    pixel_size_um overrides the file's metadata; it is required when the file has none.
    The returned DataFrame carries ``attrs``: path, pixel_size_um, n_frames, warnings.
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
    table = analyze_frames(frames, float(px), n_modes=n_modes, progress=progress)
    if len(meta.frame_numbers) == len(table):     # the file's own numbering (a damaged page leaves a gap)
        table["frame"] = np.asarray(meta.frame_numbers, dtype=table["frame"].dtype)
        table["page"] = np.asarray(meta.pages, dtype=table["page"].dtype)
    if meta.missing_frames:
        gap = pd.DataFrame([{**Measurement(flags=("unreadable_page",)).as_dict(), "frame": f, "page": pg}
                            for f, pg in zip(meta.missing_frames, meta.missing_pages)], columns=COLUMNS)
        table = pd.concat([table, gap.astype(table.dtypes.to_dict())], ignore_index=True)
        table = table.sort_values("frame", kind="stable", ignore_index=True)
    if meta.frame_interval_s and not meta.flattened:
        table.insert(1, "t_s", table["frame"] * meta.frame_interval_s)
    table.attrs.update(path=meta.path, pixel_size_um=float(px), n_frames=len(table),
                       warnings=list(meta.warnings), missing_frames=list(meta.missing_frames))
    return table
