"""Synthetic fluorescence camera: what the microscope would see of a simulated membrane.

``Camera`` holds the optics and the sensor; ``render_frame`` turns a triangulated membrane in
micrometres into a camera frame (ADU). Image axes: column index = lab x, row index = lab y,
the image centre at lab (x, y) = ``center_um``; the focal plane is z = ``focal_z_um``.
"""
from __future__ import annotations

from .config import Camera
from ..image_coordinates import lab_to_pixel, pixel_to_lab_um
from .render import render_frame

__all__ = ["Camera", "render_frame", "pixel_to_lab_um", "lab_to_pixel"]
