"""Surface extents from local quadratic fits against exact ellipsoid extents."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bisolver.surface import geometry as geo
from bisolver.surface.extents import surface_lengths
from bisolver.surface.mesh import icosphere

SEMI = np.array([1.6, 0.9, 0.7])     # exact extents 3.2, 1.8, 1.4


def _errors(level: int) -> tuple[float, float]:
    """Largest |D - D_exact| over 20 rotated ellipsoids: (vertex extents, surface extents)."""
    v, f = icosphere(level)
    exact = 2 * SEMI
    d_exact = (exact[0] - exact[1]) / (exact[0] + exact[1])
    ev, ef = [], []
    for seed in range(20):
        w = (v @ Rotation.random(random_state=seed).as_matrix().T) * SEMI
        lv = np.array(geo.lengths(w))
        lf = np.array(surface_lengths(w, f))
        assert np.all(lf >= lv - 1e-15)          # a fit only extends the vertex extent
        ev.append(abs((lv[0] - lv[1]) / (lv[0] + lv[1]) - d_exact))
        ef.append(abs((lf[0] - lf[1]) / (lf[0] + lf[1]) - d_exact))
    return max(ev), max(ef)


def test_surface_extents_converge_at_fourth_order():
    v3, f3 = _errors(3)
    v4, f4 = _errors(4)
    assert f3 < 1e-4 and f3 < v3 / 10          # measured 7.4e-5 against 1.5e-3
    assert np.log2(f3 / f4) > 3.5               # measured 4.4 (vertex extents: 2.4)
    assert np.log2(v3 / v4) < 3.0


def test_tip_on_a_vertex_is_kept_exactly():
    v, f = icosphere(3)
    assert np.allclose(surface_lengths(v, f), 2.0, rtol=0, atol=1e-14)


@pytest.mark.parametrize("shape", ["prolate", "oblate"])
def test_vesicle_lengths_use_the_surface(shape):
    import bisolver

    ves = bisolver.make_vesicle(0.8, level=2, shape=shape, relax=False)
    lv, lf = np.array(geo.lengths(ves.vertices)), np.array(ves.lengths())
    assert np.all(lf >= lv) and np.all(lf - lv < 0.05)
    assert ves.deformation() == pytest.approx((lf[0] - lf[1]) / (lf[0] + lf[1]), abs=1e-15)


def test_unresolved_tip_keeps_the_vertex_extent():
    """A level-2 shape from an LAOE run (nu 0.8, Ca 6, De 1, t = 0.755) whose x-tips are
    conical: a quadratic fit there misses its stencil by 0.14 and would add 0.2 to lx (D off
    by 0.07); the residual test keeps the vertex values."""
    from pathlib import Path

    v = np.load(Path(__file__).parent / "data" / "level2_unresolved_tip.npy")
    f = icosphere(2)[1]
    lv, lf = np.array(geo.lengths(v)), np.array(surface_lengths(v, f))
    assert lf[0] == lv[0]                      # both x-ends fall back
    assert np.all(lf - lv < 0.02)
