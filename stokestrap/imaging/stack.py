"""read_stack: microscopy TIFF stacks (single/multi-page TIFF, ImageJ hyperstacks, OME-TIFF) as
(n, H, W) frames with the pixel size from the metadata (tifffile).

Pixel size, in order: OME PhysicalSizeX (with its unit); ImageJ XResolution (pixels per
``unit``, the ImageJ 'unit' field); plain TIFF XResolution with ResolutionUnit inch or cm
(72 or 1 pixels per inch are treated as "not set"). Channels: one channel is returned
(``channel``, default 0); all other non-YX axes (T, Z, ...) are flattened into frames in file
order. Damaged files are read as far as they can be: when tifffile's series reader fails
(e.g. "incompatible keyframe" from a damaged IFD), pages are read one by one, unreadable ones
are skipped, and every problem goes into ``meta.warnings`` (and a Python warning).
"""
from __future__ import annotations

import logging
import math
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import tifffile

_UNIT_UM = {"micron": 1.0, "microns": 1.0, "um": 1.0, "µm": 1.0, "\u03bcm": 1.0, "\\u00B5m": 1.0,
            "nm": 1e-3, "nanometer": 1e-3, "mm": 1e3, "millimeter": 1e3, "cm": 1e4, "m": 1e6,
            "pm": 1e-6, "å": 1e-4, "angstrom": 1e-4}


@dataclass
class StackMeta:
    """What read_stack learnt about a file: pixel size (um, None if unknown), axes, warnings."""

    path: str
    pixel_size_um: float | None
    axes: str                       # axes of the stored series, e.g. "TCYX"; "" if read page-wise
    shape: tuple[int, ...]          # shape of the stored series (or of the pages read)
    channel: int | None             # channel returned (None: the file has no channel axis)
    n_channels: int
    kind: str                       # "ome" | "imagej" | "tiff"
    frame_interval_s: float | None = None
    warnings: list[str] = field(default_factory=list)


class StackError(ValueError):
    """A file that cannot be read as an image stack; the message names the parameter."""


def _warn(meta_warnings: list[str], msg: str) -> None:
    meta_warnings.append(msg)
    warnings.warn(msg, RuntimeWarning, stacklevel=3)


def _ome_pixel_size(xml: str) -> float | None:
    try:
        root = ET.fromstring(xml)
    except ET.ParseError:
        return None
    for el in root.iter():
        if el.tag.endswith("Pixels") and "PhysicalSizeX" in el.attrib:
            v = float(el.attrib["PhysicalSizeX"])
            unit = el.attrib.get("PhysicalSizeXUnit", "µm")
            f = _UNIT_UM.get(unit.strip().lower(), _UNIT_UM.get(unit.strip()))
            return v * f if f is not None and v > 0 else None
    return None


def _tiff_pixel_size(page, ij: dict | None) -> float | None:
    tags = page.tags
    if "XResolution" not in tags:
        return None
    num, den = tags["XResolution"].value
    if not num or not den:
        return None
    ppu = num / den                                 # pixels per unit
    if ij is not None and ij.get("unit"):
        f = _UNIT_UM.get(str(ij["unit"]).strip().lower())
        return (f / ppu) if f is not None else None
    unit = int(tags["ResolutionUnit"].value) if "ResolutionUnit" in tags else 2
    if unit == 2 and ppu not in (72.0, 1.0):        # inch
        return 25400.0 / ppu
    if unit == 3:                                   # centimetre
        return 1e4 / ppu
    return None


def _pages_one_by_one(tf: tifffile.TiffFile, n_channels: int, channel: int, msgs: list[str],
                      n_images: int | None = None) -> np.ndarray:
    frames, shape0 = [], None
    n_pages = len(tf.pages) if not n_images else min(len(tf.pages), n_images)
    for i in range(n_pages):
        if n_channels > 1 and i % n_channels != channel:
            continue
        try:
            page = tf.pages[i]
            a = page.asarray()
        except Exception as exc:     # damaged IFD or data: keep what was read so far
            _warn(msgs, f"page {i}: unreadable ({type(exc).__name__}: {exc}); skipped")
            continue
        a = np.squeeze(a)
        if shape0 is None:
            shape0 = a.shape
        if a.shape != shape0:
            _warn(msgs, f"page {i}: shape {a.shape} differs from page 0 {shape0}; skipped")
            continue
        frames.append(a)
    if not frames:
        raise StackError("path: no readable image data in the file")
    return np.stack(frames)


def read_stack(path, channel: int | None = None) -> tuple[np.ndarray, StackMeta]:
    """Frames (n, H, W) of one channel of a TIFF/ImageJ/OME-TIFF file and its StackMeta.

    channel: index of the channel to return for multi-channel files (default 0).
    Raises ValueError naming ``path`` for a missing, empty, non-TIFF or non-image file and
    ``channel`` for a channel the file does not have.
    """
    p = Path(os.fspath(path))
    if not p.is_file():
        raise StackError(f"path: no such file: {p}")
    if p.stat().st_size == 0:
        raise StackError(f"path: file is empty: {p}")
    if channel is not None and (not isinstance(channel, (int, np.integer)) or channel < 0):
        raise StackError(f"channel: must be an integer >= 0, got {channel!r}")
    log = logging.getLogger("tifffile")
    level = log.level
    log.setLevel(logging.CRITICAL)      # its complaints about damaged IFDs go to meta.warnings
    try:
        return _read(p, channel)
    finally:
        log.setLevel(level)


def _read(p: Path, channel: int | None) -> tuple[np.ndarray, StackMeta]:
    msgs: list[str] = []
    try:
        tf = tifffile.TiffFile(p)
    except Exception as exc:
        raise StackError(f"path: not a readable TIFF file ({type(exc).__name__}: {exc}): {p}") from None
    with tf:
        if len(tf.pages) == 0:
            raise StackError(f"path: TIFF file has no images: {p}")
        kind = "ome" if tf.is_ome else "imagej" if tf.is_imagej else "tiff"
        ij = tf.imagej_metadata if tf.is_imagej else None
        try:
            page0 = tf.pages[0]
            px = _ome_pixel_size(tf.ome_metadata) if tf.is_ome else None
            if px is None:
                px = _tiff_pixel_size(page0, ij)
        except Exception as exc:
            raise StackError(f"path: first image unreadable ({type(exc).__name__}: {exc}): {p}") from None
        interval = None
        if ij is not None and ij.get("finterval"):
            interval = float(ij["finterval"])
        n_ch = int(ij.get("channels", 1)) if ij else 1
        axes, shape = "", ()
        ch_sel = channel if channel is not None else 0
        try:
            series = tf.series
            s = series[0]
            axes, shape = s.axes, tuple(s.shape)
            same = [q for q in series if q.axes == s.axes and q.shape == s.shape and q.dtype == s.dtype]
            if len(series) > 1 and len(same) == len(series):        # pages written one by one
                arr = np.stack([q.asarray() for q in series])
                axes, shape = "I" + axes, (len(series),) + shape
            else:
                if len(series) > 1:
                    _warn(msgs, f"file holds {len(series)} different series; read series 0 only")
                arr = s.asarray()
        except Exception as exc:
            _warn(msgs, f"series reader failed ({type(exc).__name__}: {exc}); reading pages one by one")
            if n_ch > 1 and ch_sel >= n_ch:
                raise StackError(f"channel: file has {n_ch} channels, got {channel}") from None
            arr = _pages_one_by_one(tf, n_ch, ch_sel, msgs, int(ij.get("images", 0)) if ij else None)
            if n_ch > 1:
                _warn(msgs, f"returned channel {ch_sel} of {n_ch} from the pages that could be read")
            axes = ""
            shape = arr.shape
        else:
            if "C" in axes:
                ci = axes.index("C")
                n_ch = arr.shape[ci]
                if ch_sel >= n_ch:
                    raise StackError(f"channel: file has {n_ch} channels, got {channel}")
                arr = np.take(arr, ch_sel, axis=ci)
                rest = axes.replace("C", "")
            else:
                n_ch = 1
                rest = axes
            if "S" in rest:                          # RGB samples: average to grey
                si = rest.index("S")
                arr = arr.mean(axis=si)
                rest = rest.replace("S", "")
                _warn(msgs, "colour samples averaged to grey")
            if not rest.endswith("YX"):
                raise StackError(f"path: image axes {axes!r} have no trailing Y, X plane")
    if arr.ndim < 2:
        raise StackError(f"path: image has wrong dimensions {arr.shape} (need H x W >= 8 x 8)")
    H, W = arr.shape[-2:]
    if H < 8 or W < 8:
        raise StackError(f"path: image has wrong dimensions {arr.shape} (need H x W >= 8 x 8)")
    frames = arr.reshape(-1, H, W)
    if px is None:
        _warn(msgs, "pixel size not found in the metadata")
    elif not (math.isfinite(px) and 1e-4 < px < 1e4):
        _warn(msgs, f"implausible pixel size {px} um in the metadata; ignored")
        px = None
    meta = StackMeta(path=str(p), pixel_size_um=px, axes=axes, shape=tuple(shape),
                     channel=(ch_sel if n_ch > 1 else None), n_channels=n_ch, kind=kind,
                     frame_interval_s=interval, warnings=msgs)
    return frames, meta
