"""First-order geometry: areas, volumes, reduced volume, lengths, angles against exact values."""
from __future__ import annotations

import numpy as np

from bisolver.surface import geometry as G
from bisolver.surface.mesh import icosphere


def _cube():
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    # outward triangles of the unit cube (two per face)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


def test_cube_exact():
    v, f = _cube()
    assert np.isclose(G.total_area(v, f), 6.0) and np.isclose(G.enclosed_volume(v, f), 1.0)
    assert np.isclose(G.enclosed_volume(v + 3.0, f), 1.0)          # translation invariant
    assert np.isclose(G.vertex_areas(v, f).sum(), 6.0)
    assert G.lengths(v) == (1.0, 1.0, 1.0)
    assert np.isclose(G.min_angle_deg(v, f), 45.0)
    np.testing.assert_allclose(G.triangle_angles(v, f).sum(axis=1), np.pi)


def test_sphere_area_volume_converge_second_order():
    ea, ev = [], []
    for k in (2, 3, 4):
        v, f = icosphere(k)
        ea.append(4 * np.pi - G.total_area(v, f))
        ev.append(4 * np.pi / 3 - G.enclosed_volume(v, f))
    assert min(ea) > 0 and min(ev) > 0                      # inscribed polyhedron
    assert np.all(np.log2(np.array(ea[:-1]) / ea[1:]) > 1.9)
    assert np.all(np.log2(np.array(ev[:-1]) / ev[1:]) > 1.9)


def test_reduced_volume_and_radius():
    assert np.isclose(G.reduced_volume(4 * np.pi, 4 * np.pi / 3), 1.0)
    assert np.isclose(G.reduced_volume(4 * np.pi * 4, 4 * np.pi / 3 * 8), 1.0)   # scale free
    assert np.isclose(G.equivalent_radius(4 * np.pi * 9), 3.0)


def test_normals_unit_outward():
    v, f = icosphere(2)
    n = G.vertex_normals(v, f)
    assert np.allclose(np.linalg.norm(n, axis=1), 1) and np.all(np.einsum("ij,ij->i", n, v) > 0.99)
    fn = G.face_normals(v, f)
    assert np.allclose(np.linalg.norm(fn, axis=1), 1)


def test_one_pass_area_volume_and_min_angle_match_the_numpy_forms():
    """The numba kernels of the time step (area, volume, their gradients, smallest angle)
    against the plain numpy definitions on a randomly perturbed icosphere."""
    v, f = icosphere(3)
    rng = np.random.default_rng(3)
    v = v * (1.0 + 0.1 * rng.normal(size=(len(v), 1))) + 0.02 * rng.normal(size=v.shape)
    area, volume, gA, gV = G.area_volume_and_gradients(v, f)
    assert abs(area - G.total_area(v, f)) < 1e-13 and abs(volume - G.enclosed_volume(v, f)) < 1e-13
    # directional derivatives against central differences
    d = rng.normal(size=v.shape)
    h = 1e-6
    dA = (G.total_area(v + h * d, f) - G.total_area(v - h * d, f)) / (2 * h)
    dV = (G.enclosed_volume(v + h * d, f) - G.enclosed_volume(v - h * d, f)) / (2 * h)
    assert abs(np.sum(gA * d) - dA) < 1e-6 * abs(dA) and abs(np.sum(gV * d) - dV) < 1e-6 * abs(dV)
    assert abs(G.min_angle_deg(v, f) - np.degrees(G.triangle_angles(v, f).min())) < 1e-10
