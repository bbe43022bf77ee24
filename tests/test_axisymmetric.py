"""Solid-of-revolution volume and area against analytic solids (sphere, spheroids, capsule)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from stokestrap.imaging.axisymmetric import polygon_moments, revolve_contour, spheroid_area_volume


def ellipse(a: float, b: float, n: int, angle: float = 0.0, shift=(0.0, 0.0)):
    t = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    x, y = a * np.cos(t), b * np.sin(t)
    c, s = math.cos(angle), math.sin(angle)
    return shift[0] + c * x - s * y, shift[1] + s * x + c * y


def test_sphere_converges_second_order():
    errs = []
    for n in (64, 128, 256, 512):
        r = revolve_contour(*ellipse(3.0, 3.0, n))
        errs.append(abs(r.area / (4 * math.pi * 9.0) - 1.0))
        assert r.nu == pytest.approx(1.0, abs=5e-3)
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 1.9) and np.all(orders < 2.1)
    assert errs[-1] < 1e-4


@pytest.mark.parametrize("a,b", [(12.0, 8.0), (10.0, 9.5), (20.0, 5.0)])
def test_prolate_spheroid_rotated_and_shifted(a, b):
    A, V = spheroid_area_volume(a, b)
    r = revolve_contour(*ellipse(a, b, 2048, angle=0.7, shift=(3.0, -11.0)))
    assert r.area == pytest.approx(A, rel=2e-5)
    assert r.volume == pytest.approx(V, rel=2e-5)
    assert r.centroid[0] == pytest.approx(3.0, abs=1e-9)
    assert r.centroid[1] == pytest.approx(-11.0, abs=1e-9)
    assert math.cos(r.axis_angle_rad - 0.7) ** 2 == pytest.approx(1.0, abs=1e-9)
    assert r.nu == pytest.approx(3 * V / (4 * math.pi * (A / (4 * math.pi)) ** 1.5), rel=1e-4)


def test_oblate_spheroid_about_the_short_axis():
    # revolving an ellipse about its short axis gives the oblate spheroid
    a, b = 10.0, 6.0
    A, V = spheroid_area_volume(b, a)         # symmetry semi-axis b (short), equatorial a
    r = revolve_contour(*ellipse(a, b, 2048), axis_angle_rad=math.pi / 2)
    assert r.area == pytest.approx(A, rel=2e-5)
    assert r.volume == pytest.approx(V, rel=2e-5)


def test_capsule():
    # stadium: straight length L between two semicircles of radius rho -> capsule
    L, rho, n = 8.0, 3.0, 4000
    s = np.linspace(0, 2 * L + 2 * math.pi * rho, n, endpoint=False)
    pts = []
    for si in s:
        if si < L:
            pts.append((-L / 2 + si, -rho))
        elif si < L + math.pi * rho:
            t = (si - L) / rho - math.pi / 2
            pts.append((L / 2 + rho * math.cos(t), rho * math.sin(t)))
        elif si < 2 * L + math.pi * rho:
            pts.append((L / 2 - (si - L - math.pi * rho), rho))
        else:
            t = (si - 2 * L - math.pi * rho) / rho + math.pi / 2
            pts.append((-L / 2 + rho * math.cos(t), rho * math.sin(t)))
    x, y = np.array(pts).T
    r = revolve_contour(x, y)
    assert r.volume == pytest.approx(math.pi * rho ** 2 * L + 4 / 3 * math.pi * rho ** 3, rel=1e-5)
    assert r.area == pytest.approx(2 * math.pi * rho * L + 4 * math.pi * rho ** 2, rel=1e-5)


def test_halves_are_revolved_separately_and_averaged():
    # upper half: semicircle radius 1; lower half: semi-ellipse with half-height 0.5
    t = np.linspace(0, 2 * math.pi, 4096, endpoint=False)
    x = np.cos(t)
    y = np.where(t < math.pi, np.sin(t), 0.5 * np.sin(t))
    r = revolve_contour(x, y, axis_angle_rad=0.0, axis_point=(0.0, 0.0))
    A_lo, V_lo = spheroid_area_volume(1.0, 0.5)
    vols = sorted(r.volumes)
    assert vols[0] == pytest.approx(V_lo, rel=1e-5)
    assert vols[1] == pytest.approx(4 / 3 * math.pi, rel=1e-5)
    assert r.volume == pytest.approx(0.5 * (V_lo + 4 / 3 * math.pi), rel=1e-5)
    assert r.area == pytest.approx(0.5 * (A_lo + 4 * math.pi), rel=1e-5)


def test_orientation_and_start_point_do_not_matter():
    x, y = ellipse(7.0, 4.0, 600, angle=0.3)
    r1 = revolve_contour(x, y)
    r2 = revolve_contour(x[::-1], y[::-1])
    r3 = revolve_contour(np.roll(x, 137), np.roll(y, 137))
    for r in (r2, r3):
        assert r.volume == pytest.approx(r1.volume, rel=1e-12)
        assert r.area == pytest.approx(r1.area, rel=1e-12)


def test_polygon_moments_of_a_rectangle():
    x = np.array([0.0, 4.0, 4.0, 0.0])
    y = np.array([0.0, 0.0, 2.0, 2.0])
    area, cx, cy, J = polygon_moments(x, y)
    assert (area, cx, cy) == pytest.approx((8.0, 2.0, 1.0))
    assert J == pytest.approx(np.array([[16 / 12, 0], [0, 4 / 12]]))


def test_spheroid_formula_is_continuous_at_the_sphere():
    for c in (1.0 - 1e-7, 1.0, 1.0 + 1e-7):
        A, V = spheroid_area_volume(c, 1.0)
        assert A == pytest.approx(4 * math.pi, rel=1e-6)
        assert V == pytest.approx(4 / 3 * math.pi, rel=1e-6)


def test_bad_contours_raise():
    with pytest.raises(ValueError, match="contour"):
        revolve_contour([0, 1, 2], [0, 1, 0])
    x, y = ellipse(2, 1, 32)
    x[3] = np.nan
    with pytest.raises(ValueError, match="contour"):
        revolve_contour(x, y)


def test_principal_axis_angle_matches_the_eigenvector():
    from stokestrap.imaging.axisymmetric import principal_axis_angle

    rng = np.random.default_rng(0)
    for _ in range(20):
        M = rng.normal(size=(2, 2))
        J = M @ M.T
        e = np.linalg.eigh(J)[1][:, 1]
        phi = principal_axis_angle(J)
        assert abs(abs(math.cos(phi) * e[0] + math.sin(phi) * e[1]) - 1.0) < 1e-12
