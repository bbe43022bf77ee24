"""detect_stack: every vesicle of every frame of a field stack, one table row per vesicle and frame.

Each frame is searched by ``detect_field`` (the field detector of ``detect_vesicles``, unchanged),
so a one-frame file gives exactly the rings ``detect_vesicles`` finds in it. Columns: frame
(the file's number), t_s (when the file has a frame interval), vesicle (the ring's number within
its frame, as the overlay labels it), every column of ``detect_vesicles``, flags (why a ring is
not ``ok`` or where it is doubtful: ``incomplete_ring``, ``rough_contour``, ``out_of_focus``,
``touching``; "" when none) and page (the TIFF page).

A stack of several frames is linked into tracks by trackpy (the optional extra ``[tracking]``):
``particle`` numbers each vesicle through the frames (0, 1, ... in order of first appearance),
so ``table.groupby("particle")`` gives D(t), nu(t), a(t) of every vesicle in view. Linking is
on the Fiji positions ``x``, ``y`` (um); a vesicle may move at most ``search_range_um`` between
frames (default: half the median ring radius, below which two vesicles' centres never come,
since vesicles do not overlap) and vanish for up to ``memory`` frames.
"""
from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .detect import VESICLE_COLUMNS, DetectorSettings, FieldResult, detect_field
from .measure import check_pixel_size
from .stack import StackMeta, read_stack

LINK_MEMORY = 3            # frames a vesicle may be missed (out of focus, touching the border) and keep its id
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
                  progress: Callable[[Iterable], Iterable] | None = None, link: bool | None = None,
                  search_range_um: float | None = None, memory: int = LINK_MEMORY) -> FieldStack:
    """Read a stack (read_stack; or take an (n, H, W) / (H, W) array) and detect every vesicle
    of every frame (detect_field); see the module docstring for the table.

    pixel_size_um overrides the file's metadata and is required when it has none. link: join
    the frames into tracks (``particle`` column; link_vesicles); None (default): when there is
    more than one frame and trackpy is installed (else a warning says the frames are not
    linked); True: required (ImportError naming the extra when trackpy is missing). The table's
    ``attrs``: path, pixel_size_um, n_frames, frame_shape, warnings, missing_frames, and when
    linked search_range_um, memory, n_particles.
    """
    if link is not None and not isinstance(link, bool):
        raise ValueError(f"link: must be True, False or None, got {link!r}"[:200])
    check_link_parameters(search_range_um, memory)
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
    if link is None and len(frames) > 1:
        link = trackpy_available()
        if not link:
            table.attrs["warnings"].append("frames not linked into tracks (no particle column): trackpy is not "
                                           "installed; pip install 'stokestrap[tracking]'")
    if link:
        table = link_vesicles(table, search_range_um, memory)       # rows (and so contours) keep their order
    return FieldStack(table=table, contours_px=contours, frames=kept, images=images, meta=meta)


def detect_stack(path, pixel_size_um: float | None = None, **kwargs) -> pd.DataFrame:
    """The table of detect_fields: every vesicle of every frame (keywords as detect_fields)."""
    return detect_fields(path, pixel_size_um, **kwargs).table


def trackpy_available() -> bool:
    try:
        import trackpy  # noqa: F401
    except ImportError:
        return False
    return True


def check_link_parameters(search_range_um, memory) -> None:
    import math
    if search_range_um is not None and (isinstance(search_range_um, bool)
                                        or not isinstance(search_range_um, (int, float, np.integer, np.floating))
                                        or not (math.isfinite(search_range_um) and search_range_um > 0)):
        raise ValueError(f"search_range_um: must be a number > 0 (um), got {search_range_um!r}"[:200])
    if isinstance(memory, bool) or not isinstance(memory, (int, np.integer)) or not 0 <= memory <= 1000:
        raise ValueError(f"memory: must be an integer in [0, 1000] (frames), got {memory!r}"[:200])


def link_vesicles(table: pd.DataFrame, search_range_um: float | None = None,
                  memory: int = LINK_MEMORY) -> pd.DataFrame:
    """The table (rows of several frames) with a ``particle`` column linking each vesicle through
    the frames (trackpy.link on x, y in um), numbered 0, 1, ... by first appearance; rows stay
    in their order. search_range_um: largest step between frames (default: half the median
    radius_um); memory: frames a vesicle may be missed and keep its number."""
    check_link_parameters(search_range_um, memory)
    try:
        import trackpy
    except ImportError:
        raise ImportError("linking the frames of a stack needs trackpy: pip install 'stokestrap[tracking]'") from None
    out = table.copy()
    out.attrs = dict(table.attrs)
    if not len(out):
        out["particle"] = pd.Series(dtype=np.int64)
        out.attrs.update(search_range_um=search_range_um, memory=int(memory), n_particles=0)
        return out
    sr = float(search_range_um) if search_range_um is not None else 0.5 * float(np.median(out["radius_um"]))
    trackpy.quiet()
    f = pd.DataFrame({"x": out["x"].to_numpy(), "y": out["y"].to_numpy(), "frame": out["frame"].to_numpy()})
    try:
        linked = trackpy.link(f, sr, pos_columns=["x", "y"], t_column="frame", memory=int(memory))
    except trackpy.SubnetOversizeException:
        raise ValueError(f"search_range_um: {sr:g} um joins too many vesicles into one linking problem; "
                         "pass a smaller one") from None
    raw = linked["particle"].reindex(f.index).to_numpy()
    first = {}
    for pid in raw:                       # numbered by first appearance (rows are in frame order)
        first.setdefault(int(pid), len(first))
    out.insert(out.columns.get_loc("vesicle") + 1, "particle", np.array([first[int(p)] for p in raw], dtype=np.int64))
    out.attrs.update(search_range_um=sr, memory=int(memory), n_particles=len(first))
    return out
