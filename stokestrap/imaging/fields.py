"""detect_stack: every vesicle of every frame of a field stack, one table row per vesicle and frame.

Each frame is searched by ``detect_field`` (the field detector of ``detect_vesicles``, unchanged),
so a one-frame file gives exactly the rings ``detect_vesicles`` finds in it. Columns: frame
(the file's number), t_s (when the file has a frame interval), vesicle (the ring's number within
its frame, as the overlay labels it), every column of ``detect_vesicles``, flags (why a ring is
not ``ok`` or where it is doubtful: ``incomplete_ring``, ``rough_contour``, ``out_of_focus``,
``touching``; "" when none) and page (the TIFF page).
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .detect import VESICLE_COLUMNS, DetectorSettings, FieldResult, detect_field
from .measure import check_pixel_size
from .stack import StackMeta, read_stack

FIELD_COLUMNS = ["frame", "vesicle", *VESICLE_COLUMNS, "flags", "page"]


@dataclass
class FieldStack:
    """What detect_fields found: the table, each row's contour (pixels, (n, 2) col, row), and the
    full FieldResult (aggregates, tether mask) of the first and last frames, for overlays."""

    table: pd.DataFrame
    contours_px: list[np.ndarray]
    frames: dict[int, FieldResult] = field(default_factory=dict, repr=False)   # table frame -> result
    images: dict[int, np.ndarray] = field(default_factory=dict, repr=False)    # table frame -> its image
    meta: StackMeta | None = field(default=None, repr=False)


def ring_flags(row, s: DetectorSettings) -> str:
    """Comma-separated reasons to doubt one ring of a detect_vesicles table ("" : none)."""
    out = []
    if row["coverage"] < s.ok_min_coverage:
        out.append("incomplete_ring")
    if not row["residual_um"] < s.ok_max_residual_fraction * row["radius_um"]:
        out.append("rough_contour")
    if not row["in_focus"]:
        out.append("out_of_focus")
    if row["touching"]:
        out.append("touching")
    return ",".join(out)


def detect_fields(path, pixel_size_um: float | None = None, *, channel: int | None = None,
                  min_radius_um: float = 1.5, max_radius_um: float = 30.0,
                  settings: DetectorSettings | None = None,
                  progress: Callable[[Iterable], Iterable] | None = None) -> FieldStack:
    """Read a stack (read_stack; or take an (n, H, W) / (H, W) array) and detect every vesicle
    of every frame (detect_field); see the module docstring for the table.

    pixel_size_um overrides the file's metadata and is required when it has none. The table's
    ``attrs``: path, pixel_size_um, n_frames, frame_shape, warnings, missing_frames.
    """
    s = DetectorSettings() if settings is None else settings
    if isinstance(path, np.ndarray):
        frames = path[None] if path.ndim == 2 else path
        meta = StackMeta(path="<array>", pixel_size_um=None, axes="", shape=frames.shape, channel=None,
                         n_channels=1, kind="array")
    else:
        frames, meta = read_stack(path, channel=channel)
    if frames.ndim != 3 or frames.shape[0] == 0:
        raise ValueError(f"frames: must be an (n, H, W) array with n >= 1, got shape {frames.shape}")
    px = pixel_size_um if pixel_size_um is not None else meta.pixel_size_um
    if px is None:
        raise ValueError("pixel_size_um: not in the file's metadata; pass it (e.g. --pixel-size 0.24)")
    px = check_pixel_size(px)
    numbers = list(meta.frame_numbers) if len(meta.frame_numbers) == len(frames) else list(range(len(frames)))
    pages = list(meta.pages) if len(meta.pages) == len(frames) else list(range(len(frames)))
    tables, contours, kept, images = [], [], {}, {}
    it = range(len(frames))
    for i in (progress(it) if progress else it):
        res = detect_field(frames[i], px, min_radius_um=min_radius_um, max_radius_um=max_radius_um, settings=s)
        t = res.vesicles.copy()
        t.insert(0, "frame", numbers[i])
        t.insert(1, "vesicle", np.arange(len(t)))
        t["flags"] = [ring_flags(r, s) for _, r in t.iterrows()] if len(t) else pd.Series(dtype=str)
        t["page"] = pages[i]
        tables.append(t[FIELD_COLUMNS])
        contours += list(res.contours_px)
        if i in (0, len(frames) - 1):
            kept[numbers[i]], images[numbers[i]] = res, frames[i]
    nonempty = [t for t in tables if len(t)]
    table = (pd.concat(nonempty, ignore_index=True) if nonempty
             else tables[0].iloc[:0].reset_index(drop=True))
    table = table.astype({"frame": np.int64, "vesicle": np.int64, "page": np.int64,
                          "in_focus": bool, "touching": bool, "ok": bool})
    if meta.frame_interval_s and not meta.flattened:
        table.insert(1, "t_s", table["frame"] * meta.frame_interval_s)
    table.attrs.update(path=meta.path, pixel_size_um=px, n_frames=len(frames),
                       frame_shape=list(frames.shape[1:]), warnings=list(meta.warnings),
                       missing_frames=list(meta.missing_frames))
    return FieldStack(table=table, contours_px=contours, frames=kept, images=images, meta=meta)


def detect_stack(path, pixel_size_um: float | None = None, **kwargs) -> pd.DataFrame:
    """The table of detect_fields: every vesicle of every frame (keywords as detect_fields)."""
    return detect_fields(path, pixel_size_um, **kwargs).table
