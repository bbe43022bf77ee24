"""Spheroids: closed-form area, volume, curvatures and the aspect ratio for a reduced volume.

A spheroid here has equatorial semi-axis ``a`` and symmetry semi-axis ``c`` (prolate c > a,
oblate c < a); in its own frame the symmetry axis is z and a point is
X(t, phi) = (a sin t cos phi, a sin t sin phi, c cos t), t in [0, pi].
With u(t) = a^2 cos^2 t + c^2 sin^2 t the principal curvatures (outward normal, a sphere
positive) are the meridional k1 = a c u^(-3/2) and the azimuthal k2 = (c/a) u^(-1/2);
H = (k1 + k2)/2, K = k1 k2. These are the analytic references of the surface tests.
"""
from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.optimize import brentq


@lru_cache(maxsize=8)
def _gauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(n)


def spheroid_area(a: float, c: float) -> float:
    """Surface area of a spheroid with equatorial semi-axis a and polar semi-axis c."""
    if a <= 0 or c <= 0:
        raise ValueError(f"semi-axes must be positive, got a={a}, c={c}")
    if abs(c - a) < 1e-12 * a:
        return 4.0 * np.pi * a * a
    if c > a:  # prolate
        e = np.sqrt(1.0 - (a / c) ** 2)
        return float(2.0 * np.pi * a * a * (1.0 + c / (a * e) * np.arcsin(e)))
    e = np.sqrt(1.0 - (c / a) ** 2)  # oblate
    return float(2.0 * np.pi * a * a * (1.0 + (1.0 - e * e) / e * np.arctanh(e)))


def spheroid_volume(a: float, c: float) -> float:
    """V = 4/3 pi a^2 c."""
    return 4.0 / 3.0 * np.pi * a * a * c


def spheroid_reduced_volume(aspect: float) -> float:
    """nu = 3 V sqrt(4 pi) / A^1.5 of a spheroid with aspect = c / a (scale-free)."""
    return float(3.0 * spheroid_volume(1.0, aspect) * np.sqrt(4.0 * np.pi) / spheroid_area(1.0, aspect) ** 1.5)


def aspect_for_reduced_volume(nu: float, shape: str) -> float:
    """Aspect ratio c/a (> 1 "prolate", < 1 "oblate") of the spheroid with reduced volume nu."""
    if not 0.0 < nu <= 1.0:
        raise ValueError(f"nu must be in (0, 1], got {nu}")
    if nu == 1.0:
        return 1.0
    g = lambda s: spheroid_reduced_volume(s) - nu  # noqa: E731
    if shape == "prolate":
        return float(brentq(g, 1.0 + 1e-12, 1e6, xtol=1e-14, rtol=1e-14))
    if shape == "oblate":
        return float(brentq(g, 1e-6, 1.0 - 1e-12, xtol=1e-15, rtol=1e-14))
    raise ValueError(f"shape must be 'prolate' or 'oblate', got {shape!r}")


def spheroid_semi_axes(nu: float, shape: str, area: float = 4.0 * np.pi) -> tuple[float, float]:
    """Semi-axes (a, c) of the spheroid with the given area and reduced volume."""
    s = aspect_for_reduced_volume(nu, shape) if nu != 1.0 else 1.0
    a = np.sqrt(area / spheroid_area(1.0, s))
    return float(a), float(a * s)


def _u(t: np.ndarray, a: float, c: float) -> np.ndarray:
    return a * a * np.cos(t) ** 2 + c * c * np.sin(t) ** 2


def spheroid_curvatures(t: np.ndarray, a: float, c: float) -> tuple[np.ndarray, np.ndarray]:
    """Principal curvatures (k1 meridional, k2 azimuthal) at polar parameter t."""
    u = _u(np.asarray(t), a, c)
    return a * c * u ** -1.5, (c / a) * u ** -0.5


def spheroid_H(t: np.ndarray, a: float, c: float) -> np.ndarray:
    """Mean curvature H = (k1 + k2)/2 (1/R on a sphere)."""
    k1, k2 = spheroid_curvatures(t, a, c)
    return 0.5 * (k1 + k2)


def spheroid_K(t: np.ndarray, a: float, c: float) -> np.ndarray:
    """Gaussian curvature K = k1 k2 = c^2 / u^2."""
    k1, k2 = spheroid_curvatures(t, a, c)
    return k1 * k2


def _dH_dt(t, a: float, c: float):
    """dH/dt in closed form (works for complex t, used for complex-step derivatives)."""
    u = a * a * np.cos(t) ** 2 + c * c * np.sin(t) ** 2
    du = (c * c - a * a) * np.sin(2.0 * t)
    return 0.5 * (-1.5 * a * c * u ** -2.5 - 0.5 * (c / a) * u ** -1.5) * du


def spheroid_laplacian_H(t: np.ndarray, a: float, c: float) -> np.ndarray:
    """Laplace-Beltrami of H: (1/(r g)) d/dt((r/g) dH/dt), r = a sin t, g = sqrt(u).

    The t-derivative is taken by complex step (exact to rounding); at the poles the limit
    2 H''(0) / g(0)^2 is used.
    """
    t = np.atleast_1d(np.asarray(t, dtype=float))
    h = 1e-30
    out = np.empty_like(t)
    tt = np.minimum(t, np.pi - t)          # H is symmetric about the equator
    pole = tt < 1e-6
    tp = tt[~pole]
    q = lambda s: a * np.sin(s) / np.sqrt(a * a * np.cos(s) ** 2 + c * c * np.sin(s) ** 2) * _dH_dt(s, a, c)  # noqa: E731
    dq = np.imag(q(tp + 1j * h)) / h
    out[~pole] = dq / (a * np.sin(tp) * np.sqrt(_u(tp, a, c)))
    if pole.any():
        d2H0 = np.imag(_dH_dt(0.0 + 1j * h, a, c)) / h
        out[pole] = 2.0 * d2H0 / (a * a)
    return out


def spheroid_bending_energy(a: float, c: float, n: int = 400) -> float:
    """W = integral of (1/2)(2H)^2 dA = 2 pi int_0^pi 2 H^2 r g dt by Gauss-Legendre (kappa = 1)."""
    x, w = _gauss(int(n))
    t = 0.5 * np.pi * (x + 1.0)
    H = spheroid_H(t, a, c)
    dA = 2.0 * np.pi * a * np.sin(t) * np.sqrt(_u(t, a, c))
    return float(0.5 * np.pi * np.sum(w * 2.0 * H * H * dA))


def spheroid_parameter(points: np.ndarray, a: float, c: float, axis: int = 2) -> np.ndarray:
    """Polar parameter t of points on the spheroid whose symmetry axis is ``axis``."""
    p = np.asarray(points, dtype=float)
    z = p[:, axis]
    rho = np.linalg.norm(np.delete(p, axis, axis=1), axis=1)
    return np.arctan2(rho / a, z / c)


def spheroid_normals(points: np.ndarray, a: float, c: float, axis: int = 2) -> np.ndarray:
    """Unit outward normals of the spheroid at points on it (gradient of the implicit function)."""
    p = np.asarray(points, dtype=float)
    scale = np.full(3, 1.0 / (a * a))
    scale[axis] = 1.0 / (c * c)
    n = p * scale
    return n / np.linalg.norm(n, axis=1)[:, None]


def spheroid_bending_force(points: np.ndarray, a: float, c: float, axis: int = 2) -> np.ndarray:
    """Analytic [[f]]_b = +dW/dX per unit area = (4KH - 4H^3 - 2 Delta_s H) n (kappa = 1).

    First variation of W = int 2 H^2 dA for a normal displacement psi n (outward n, H > 0 on
    a sphere): d(dA) = 2 H psi dA, dH = -(Delta_s psi + (4H^2 - 2K) psi)/2, hence
    dW = int (4KH - 4H^3 - 2 Delta_s H) psi dA: the paper's Eq. force_bal is +dW/dX, as
    PHYSICS.md states. The sign is checked against finite differences of W in the tests.
    """
    t = spheroid_parameter(points, a, c, axis)
    H = spheroid_H(t, a, c)
    K = spheroid_K(t, a, c)
    lap = spheroid_laplacian_H(t, a, c)
    return (4.0 * K * H - 4.0 * H ** 3 - 2.0 * lap)[:, None] * spheroid_normals(points, a, c, axis)
