"""Volume and area of a vesicle from its equatorial contour, as a solid of revolution.

The contour (closed polygon in the image plane) is revolved about its long axis (the
principal axis of largest second moment of its area, through its area centroid). Each half
(the chain from one pole to the other on either side of the axis) is revolved on its own:
a straight segment of the polygon sweeps a frustum, so for segment (u0, w0) -> (u1, w1)
    V = pi |u1 - u0| (w0^2 + w0 w1 + w1^2) / 3,   A = pi (|w0| + |w1|) sqrt(du^2 + dw^2),
exact for the polygon. V and A are the means over the two halves; then
    a = sqrt(A / 4 pi),   nu = 3 V / (4 pi a^3) = 6 sqrt(pi) V / A^(3/2).
Units: those of the contour (um -> um^3, um^2, um).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Revolution:
    """Solid of revolution of a contour: volume, area, a = sqrt(A/4pi), nu, per-half values."""

    volume: float
    area: float
    a: float
    nu: float
    volumes: tuple[float, float]
    areas: tuple[float, float]
    axis_angle_rad: float            # long axis direction in the image plane, from +x
    centroid: tuple[float, float]


def polygon_moments(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float, np.ndarray]:
    """Signed area, area centroid (cx, cy) and central second-moment tensor (2x2) of a polygon."""
    x1, y1 = np.roll(x, -1), np.roll(y, -1)
    cr = x * y1 - x1 * y
    area = 0.5 * cr.sum()
    if abs(area) < 1e-300:
        raise ValueError("contour: encloses zero area")
    cx = ((x + x1) * cr).sum() / (6.0 * area)
    cy = ((y + y1) * cr).sum() / (6.0 * area)
    sxx = ((x * x + x * x1 + x1 * x1) * cr).sum() / 12.0
    syy = ((y * y + y * y1 + y1 * y1) * cr).sum() / 12.0
    sxy = ((x * y1 + 2 * x * y + 2 * x1 * y1 + x1 * y) * cr).sum() / 24.0
    J = np.array([[sxx, sxy], [sxy, syy]]) / area - np.array([[cx * cx, cx * cy], [cx * cy, cy * cy]])
    return float(area), float(cx), float(cy), J


def principal_axis_angle(J: np.ndarray) -> float:
    """Angle (rad, in (-pi/2, pi/2]) of the eigenvector of the larger eigenvalue of a symmetric 2x2:
    0.5 atan2(2 Jxy, Jxx - Jyy)."""
    return 0.5 * math.atan2(2.0 * float(J[0, 1]), float(J[0, 0] - J[1, 1]))


def frustum_terms(u: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per segment (u0, w0) -> (u1, w1) of a profile revolved about the u axis, along the last
    axis: (du (w0^2 + w0 w1 + w1^2), (|w0| + |w1|) |segment|), whose sums times pi/3 and pi
    are the swept volume and area (module docstring)."""
    du = np.diff(u, axis=-1)
    w0, w1 = w[..., :-1], w[..., 1:]
    return du * (w0 * w0 + w0 * w1 + w1 * w1), (np.abs(w0) + np.abs(w1)) * np.hypot(du, np.diff(w, axis=-1))


def _half(u: np.ndarray, w: np.ndarray) -> tuple[float, float]:
    fv, fa = frustum_terms(u, w)
    return math.pi * abs(float(np.sum(fv))) / 3.0, math.pi * float(np.sum(fa))


def revolve_contour(x, y, axis_angle_rad: float | None = None,
                    axis_point: tuple[float, float] | None = None) -> Revolution:
    """Revolve a closed contour (x, y), open polygon without repeated end point, about its long
    axis through its area centroid (or the axis at ``axis_angle_rad`` through ``axis_point``);
    see the module docstring. ``Revolution.centroid`` is always the area centroid."""
    x = np.asarray(x, dtype=float).ravel()
    y = np.asarray(y, dtype=float).ravel()
    if x.shape != y.shape or x.size < 8:
        raise ValueError(f"contour: needs matching x, y with >= 8 points, got {x.size} and {y.size}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("contour: contains NaN or inf")
    _, cx, cy, J = polygon_moments(x, y)
    if axis_angle_rad is None:            # major principal axis of the 2x2 tensor, closed form
        axis_angle_rad = principal_axis_angle(J)
    px, py = (cx, cy) if axis_point is None else (float(axis_point[0]), float(axis_point[1]))
    c, s = math.cos(axis_angle_rad), math.sin(axis_angle_rad)
    u = (x - px) * c + (y - py) * s
    w = -(x - px) * s + (y - py) * c
    # sign changes of w: axis crossings; the poles are the outermost crossing on each side
    w1 = np.roll(w, -1)
    idx = np.nonzero((w <= 0) & (w1 > 0) | (w > 0) & (w1 <= 0))[0]
    if idx.size < 2:
        raise ValueError("contour: does not cross its own long axis twice (not a closed curve around the centroid)")
    t = w[idx] / (w[idx] - w1[idx])
    u_cross = u[idx] + t * (np.roll(u, -1)[idx] - u[idx])
    ir, il = idx[np.argmax(u_cross)], idx[np.argmin(u_cross)]
    ur, ul = float(u_cross.max()), float(u_cross.min())
    n = x.size

    def chain(i_from: int, u_from: float, i_to: int, u_to: float) -> tuple[np.ndarray, np.ndarray]:
        # from the crossing after vertex i_from to the crossing after vertex i_to, forward
        k = np.arange(i_from + 1, i_from + 1 + ((i_to - i_from) % n)) % n
        return (np.concatenate([[u_from], u[k], [u_to]]), np.concatenate([[0.0], w[k], [0.0]]))

    va, aa = _half(*chain(ir, ur, il, ul))
    vb, ab = _half(*chain(il, ul, ir, ur))
    V, A = 0.5 * (va + vb), 0.5 * (aa + ab)
    a = math.sqrt(A / (4.0 * math.pi))
    nu = 3.0 * V / (4.0 * math.pi * a ** 3)
    return Revolution(volume=V, area=A, a=a, nu=nu, volumes=(va, vb), areas=(aa, ab),
                      axis_angle_rad=float(axis_angle_rad), centroid=(cx, cy))


def spheroid_area_volume(semi_axis: float, equatorial: float) -> tuple[float, float]:
    """Exact area and volume of a spheroid with semi-axis ``semi_axis`` along its symmetry axis
    and equatorial radius ``equatorial`` (prolate if semi_axis > equatorial)."""
    c, b = float(semi_axis), float(equatorial)
    V = 4.0 / 3.0 * math.pi * b * b * c
    if abs(c - b) < 1e-12 * b:
        return 4.0 * math.pi * b * b, V
    if c > b:
        e = math.sqrt(1.0 - b * b / (c * c))
        A = 2.0 * math.pi * b * b * (1.0 + c / (b * e) * math.asin(e))
    else:
        e = math.sqrt(1.0 - c * c / (b * b))
        A = 2.0 * math.pi * b * b * (1.0 + (1.0 - e * e) / e * math.atanh(e))
    return A, V
