"""Vesicle construction (unrelaxed spheroids) and its global measures; bad input."""
from __future__ import annotations

import numpy as np
import pytest

import bisolver
from bisolver.surface import shapes as S
from bisolver.surface.construction import make_vesicle
from bisolver.surface.vesicle import Vesicle


@pytest.mark.parametrize("nu", [0.65, 0.8, 0.95])
@pytest.mark.parametrize("shape", ["prolate", "oblate"])
def test_spheroid_area_and_reduced_volume_exact(nu, shape):
    v = make_vesicle(nu, level=3, shape=shape, relax=False)
    assert abs(v.area - 4 * np.pi) < 1e-12 * 4 * np.pi
    assert abs(v.reduced_volume - nu) < 1e-12
    assert abs(v.volume - nu * 4 * np.pi / 3) < 1e-11
    lx, ly, lz = v.lengths()
    if shape == "prolate":   # long axis x
        assert lx > ly and np.isclose(ly, lz)
        assert v.deformation() > 0
    else:                    # symmetry axis z: D = 0
        assert lz < lx and np.isclose(lx, ly)
        assert abs(v.deformation()) < 1e-12
    assert np.abs(v.centroid()).max() < 1e-12


def test_spheroid_axes_close_to_analytic():
    v = make_vesicle(0.8, level=4, shape="prolate", relax=False)
    a, c = S.spheroid_semi_axes(0.8, "prolate")
    lx, ly, _ = v.lengths()
    assert abs(lx / 2 - c) < 2e-3 and abs(ly / 2 - a) < 2e-3


def test_counts_dtype_and_public_name():
    v = bisolver.make_vesicle(1.0, level=3, shape="sphere")
    assert isinstance(v, bisolver.Vesicle)
    assert v.vertices.shape == (642, 3) and v.faces.shape == (1280, 3)
    assert v.vertices.dtype == np.float64 and v.faces.dtype == np.int64
    assert abs(v.bending_energy() - 8 * np.pi) < 0.05
    assert v.min_angle_deg() > 50


def test_copy_is_independent():
    v = make_vesicle(0.9, level=2, relax=False)
    w = v.copy()
    w.vertices[0] += 1.0
    assert not np.allclose(v.vertices[0], w.vertices[0])


def test_bending_energy_of_spheroid_close_to_analytic():
    v = make_vesicle(0.9, level=4, shape="oblate", relax=False)
    lx, _, lz = v.lengths()
    W = S.spheroid_bending_energy(lx / 2, lz / 2)
    assert abs(v.bending_energy() - W) < 2e-3 * W


@pytest.mark.parametrize("kwargs, word", [
    (dict(nu=0.0), "nu"), (dict(nu=1.2), "nu"), (dict(nu=-0.5), "nu"), (dict(nu="x"), "nu"),
    (dict(nu=0.8, shape="banana"), "shape"), (dict(nu=0.9, shape="sphere"), "nu"),
    (dict(nu=0.8, level=-1), "level"), (dict(nu=0.8, level=2.5), "level"), (dict(nu=0.8, level=9), "level"),
])
def test_bad_input_names_parameter(kwargs, word):
    with pytest.raises(ValueError, match=word):
        make_vesicle(relax=False, **kwargs)


def test_a_level_1_vesicle_relaxes_where_the_preconditioners_lu_fails():
    """At nu 0.9 the level-1 relaxation met a zero pivot in the sparse LU of its preconditioner
    (with OpenBLAS's Zen kernels) and raised scipy's RuntimeError; the diagonal stands in."""
    from bisolver.surface.geometry import reduced_volume
    v = bisolver.make_vesicle(nu=0.9, level=1, shape="prolate", relax=True)
    assert reduced_volume(v.area, v.volume) == pytest.approx(0.9, rel=1e-9)
    assert 1.0 < v.energy() / (8 * np.pi) < 1.3


def test_vesicle_validates_shapes():
    with pytest.raises(ValueError, match="vertices"):
        Vesicle(np.zeros((4, 2)), np.zeros((2, 3), dtype=int))


def test_relaxed_on_a_finer_level_and_sampled_on_the_coarse_one():
    """make_vesicle(relax_level=...): the finer mesh's equilibrium at the coarse mesh's vertices,
    with area 4 pi and reduced volume nu exact, and no dimple at its tips (H > 0.5). Level 3's own
    relaxation at nu 0.64 ends in one of two minima by the machine's rounding: dimpled (H = -7.3
    at the poles, OpenBLAS's Skylake-X kernels) or not (H min -0.13, its Haswell and Zen ones),
    so only its mesh is compared."""
    from bisolver.surface.curvature import fitted_curvature
    own = bisolver.make_vesicle(0.64, level=3)
    sampled = bisolver.make_vesicle(0.64, level=3, relax_level=4)
    assert len(sampled.vertices) == 642 and np.array_equal(sampled.faces, own.faces)
    assert sampled.area == pytest.approx(4 * np.pi, rel=1e-12)
    assert bisolver.surface.geometry.reduced_volume(sampled.area, sampled.volume) == pytest.approx(0.64, rel=1e-12)
    assert fitted_curvature(sampled.vertices, sampled.faces).H.min() > 0.5
    with pytest.raises(ValueError, match="relax_level"):
        bisolver.make_vesicle(0.8, level=3, relax_level=2)
