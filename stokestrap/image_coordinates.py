"""The one mapping between image pixels and lab micrometres (camera, measure, detect, overlays).

Column index = lab x, row index = lab y (rows grow downward); pixel (0, 0) is the centre of the
top-left pixel and the image centre sits at lab (x, y) = ``center_um``:

    x_um = center_x_um + (col - (W - 1) / 2) * pixel_um,   y_um = center_y_um + (row - (H - 1) / 2) * pixel_um.

So a vesicle at lab (0, 0) with the flow x axis along x is imaged centred with its x extent
along the columns, and D = (lx - ly)/(lx + ly) of the image is the solver's D (docs/imaging.md,
"Coordinates"). Pure numpy: importing it loads neither the renderer nor the image pipeline.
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
