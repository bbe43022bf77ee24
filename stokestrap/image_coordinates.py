"""The one mapping between image pixels and lab micrometres (camera, measure, detect, overlays).

Column index = lab x, row index = lab y (rows grow downward); pixel (0, 0) is the centre of the
top-left pixel and the image centre sits at lab (x, y) = ``center_um``:

    x_um = center_x_um + (col - (W - 1) / 2) * pixel_um,   y_um = center_y_um + (row - (H - 1) / 2) * pixel_um.

So a vesicle at lab (0, 0) with the flow x axis along x is imaged centred with its x extent
along the columns, and D = (lx - ly)/(lx + ly) of the image is the solver's D (docs/imaging.md,
"Coordinates"). These are the trap camera's optical-axis (lab) coordinates, named ``x_um``,
``y_um`` in every table.

Image micrometres as Fiji (ImageJ) reads them, named ``x``, ``y`` in the tables: from the
image's top-left *corner*, pixel (col, row) covering [col, col + 1) x [row, row + 1) pixels, so
its centre is at ((col + 0.5) * pixel_um, (row + 0.5) * pixel_um) whatever ``center_um`` is:

    x = (col + 0.5) * pixel_um,   y = (row + 0.5) * pixel_um.

Pure numpy: importing it loads neither the renderer nor the image pipeline.
"""
from __future__ import annotations

import numpy as np


def pixel_to_lab_um(col, row, shape: tuple[int, int], pixel_size_um: float,
                    center_um: tuple[float, float] = (0.0, 0.0)):
    """Pixel (col, row) -> lab (x_um, y_um) for an image of ``shape`` = (H, W)."""
    H, W = shape
    return (center_um[0] + (np.asarray(col) - (W - 1) / 2.0) * pixel_size_um,
            center_um[1] + (np.asarray(row) - (H - 1) / 2.0) * pixel_size_um)


def lab_to_pixel(x_um, y_um, shape: tuple[int, int], pixel_size_um: float,
                 center_um: tuple[float, float] = (0.0, 0.0)):
    """Lab (x_um, y_um) -> pixel (col, row), the inverse of pixel_to_lab_um."""
    H, W = shape
    return ((np.asarray(x_um) - center_um[0]) / pixel_size_um + (W - 1) / 2.0,
            (np.asarray(y_um) - center_um[1]) / pixel_size_um + (H - 1) / 2.0)


def pixel_to_image_um(col, row, pixel_size_um: float):
    """Pixel (col, row) (0 = the centre of the top-left pixel) -> (x, y) um from the image's
    top-left corner, as Fiji reports positions of a scaled image."""
    return (np.asarray(col) + 0.5) * pixel_size_um, (np.asarray(row) + 0.5) * pixel_size_um


def image_um_to_pixel(x, y, pixel_size_um: float):
    """(x, y) um from the image's top-left corner (Fiji) -> pixel (col, row), the inverse of pixel_to_image_um."""
    return np.asarray(x) / pixel_size_um - 0.5, np.asarray(y) / pixel_size_um - 0.5
