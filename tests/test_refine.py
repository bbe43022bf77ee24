"""refine_vesicle: one level finer, new vertices on the smooth surface."""
import numpy as np
import pytest

import bisolver
from bisolver.surface import geometry as geo
from bisolver.surface.mesh import edges_of, euler_characteristic


def _spheroid_residual(v: np.ndarray, a: float, b: float) -> float:
    return float(np.abs(np.sqrt((v[:, 0] / a) ** 2 + (v[:, 1] ** 2 + v[:, 2] ** 2) / b ** 2) - 1).max())


@pytest.mark.parametrize("level", [3, 4])
def test_refined_spheroid_lies_on_the_spheroid(level):
    ves = bisolver.make_vesicle(0.8, level=level, relax=False)      # vertices on an exact spheroid
    a, b = ves.vertices[:, 0].max(), ves.vertices[:, 1].max()
    fine = bisolver.refine_vesicle(ves)
    assert np.array_equal(fine.faces, bisolver.make_vesicle(0.8, level=level + 1, relax=False).faces)
    assert np.array_equal(fine.vertices[:len(ves.vertices)], ves.vertices)
    e = edges_of(ves.faces)
    flat = _spheroid_residual(0.5 * (ves.vertices[e[:, 0]] + ves.vertices[e[:, 1]]), a, b)
    lifted = _spheroid_residual(fine.vertices, a, b)
    assert lifted < flat / 10            # measured at level 3: 1.2e-4 against 3.4e-3
    # the polyhedron through the spheroid's vertices holds nu = 0.8; the finer one is fuller
    assert 0.8 < geo.reduced_volume(fine.area, fine.volume) < 0.8 + 0.1 * 4.0 ** -level


def test_refined_relaxed_vesicle_is_a_valid_mesh():
    ves = bisolver.make_vesicle(0.8, level=3, relax=True)
    fine = bisolver.refine_vesicle(ves)
    assert len(fine.vertices) == 10 * 4 ** 4 + 2 and euler_characteristic(len(fine.vertices), fine.faces) == 2
    assert fine.min_angle_deg() > 20
    # a finer polyhedron on the same smooth surface has a little more area (unit sphere,
    # level 3 -> 4: +0.36 %); measured +0.7 % for this prolate shape
    assert 0 < fine.area / ves.area - 1 < 1e-2
