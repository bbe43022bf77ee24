"""Overlay images for checking detections by eye: contours, centres, aggregates, tethers."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..image_coordinates import lab_to_pixel


def to_display(frame, percentile: float = 99.7) -> np.ndarray:
    """Grey frame -> 8-bit BGR, stretched from its 0.5th to ``percentile``-th percentile."""
    a = np.asarray(frame, dtype=np.float32)
    lo, hi = np.percentile(a, [0.5, percentile])
    g = np.clip((a - lo) / max(hi - lo, 1e-6) * 255.0, 0, 255).astype(np.uint8)
    return cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)


def field_overlay(frame, result, scale: float = 1.0, labels: bool = True) -> np.ndarray:
    """BGR overlay of a detect_field result: in-focus vesicles green, out-of-focus yellow,
    aggregates red circles, tethers blue; each vesicle numbered by its table row."""
    ov = to_display(frame)
    if result.tether_mask is not None:
        ov[result.tether_mask > 0] = (0.4 * ov[result.tether_mask > 0] + np.array([153, 60, 0])).astype(np.uint8)
    if scale != 1.0:
        ov = cv2.resize(ov, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR)
    s = scale
    for k, (row, c) in enumerate(zip(result.vesicles.itertuples(), result.contours_px)):
        colour = (0, 255, 0) if row.in_focus else (0, 215, 255)
        pts = np.round((c + 0.5) * s - 0.5).astype(np.int32)
        cv2.polylines(ov, [pts], True, colour, 1, cv2.LINE_AA)
        cx, cy = int(round(row.x_px * s)), int(round(row.y_px * s))
        cv2.drawMarker(ov, (cx, cy), colour, cv2.MARKER_CROSS, 6, 1)
        if labels:
            cv2.putText(ov, str(k), (cx + 3, cy - 3), cv2.FONT_HERSHEY_SIMPLEX, 0.35, colour, 1, cv2.LINE_AA)
    for row in result.aggregates.itertuples():
        cv2.circle(ov, (int(round(row.x_px * s)), int(round(row.y_px * s))), max(3, int(round(row.r_px * s)) + 2),
                   (0, 0, 255), 1, cv2.LINE_AA)
    return ov


def measurement_overlay(frame, m, pixel_size_um: float, center_um=(0.0, 0.0)) -> np.ndarray:
    """BGR overlay of one measure() result: the smoothed contour and the centroid."""
    ov = to_display(frame)
    H, W = np.asarray(frame).shape[:2]
    if m.contour_um.size:
        col, row = lab_to_pixel(m.contour_um[:, 0], m.contour_um[:, 1], (H, W), pixel_size_um, center_um)
        cv2.polylines(ov, [np.round(np.column_stack([col, row])).astype(np.int32)], True, (0, 255, 0), 1, cv2.LINE_AA)
        cv2.drawMarker(ov, (int(round(m.x_px)), int(round(m.y_px))), (0, 0, 255), cv2.MARKER_CROSS, 8, 1)
    return ov


def save_png(path, image: np.ndarray) -> Path:
    """Write an overlay as PNG (compression 9); returns the path."""
    p = Path(path)
    if not cv2.imwrite(str(p), image, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise ValueError(f"path: could not write PNG to {p}")
    return p
