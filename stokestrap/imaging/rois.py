"""Contours as ImageJ ROIs (roifile, the optional extra ``[rois]``), so that Fiji opens them.

Each contour becomes a subpixel freehand ROI in ImageJ's pixel coordinates, in which the centre
of pixel (col, row) is at (col + 0.5, row + 0.5) (the convention of the ``x``, ``y`` columns,
image_coordinates.pixel_to_image_um, before scaling), named after its table row and placed on
its frame of a stack. ``roifile`` writes one ``.roi`` per contour into a ZIP archive: Fiji's
ROI Manager opens it (File > Open, or drag it onto Fiji) over the image.
"""
from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np


def roifile_module():
    try:
        import roifile
    except ImportError:
        raise ImportError("writing ImageJ ROIs needs roifile: pip install 'stokestrap[rois]'") from None
    return roifile


def contour_rois(contours_px, names, frames=None, n_frames: int = 1, channel: int | None = None) -> list:
    """roifile.ImagejRoi per non-empty contour ((n, 2) col, row pixels, 0 = the top-left pixel's
    centre). frames: each contour's frame (0-based), set as its stack position when the file has
    more than one frame (and as its hyperstack T position with ``channel`` as C, when given)."""
    roifile = roifile_module()
    rois = []
    for k, (c, name) in enumerate(zip(contours_px, names)):
        c = np.asarray(c, dtype=float)
        if c.ndim != 2 or c.shape[0] < 3 or not np.isfinite(c).all():
            continue
        kw = {}
        if frames is not None and n_frames > 1:
            f = int(frames[k])
            kw = dict(t=f, c=channel) if channel is not None else dict(position=f)
        rois.append(roifile.ImagejRoi.frompoints(c + 0.5, name=str(name), **kw))
    return rois


def write_rois(path: str | os.PathLike, rois: list) -> Path:
    """Write ROIs to ``path``, a ZIP archive of one .roi per contour (none: an empty archive)."""
    roifile = roifile_module()
    p = Path(path)
    if not rois:
        with zipfile.ZipFile(p, "w"):
            pass
    else:
        roifile.roiwrite(p, rois, mode="w")
    return p
