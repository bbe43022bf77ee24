"""The dumbbell measure (V+ - V-)/(V+ + V-) of the two ends along the long axis."""
import numpy as np
import pytest

import bisolver
from bisolver.surface.asymmetry import end_asymmetry, half_volumes, long_axis
from bisolver.surface.geometry import enclosed_volume


def _pear(level: int) -> tuple[np.ndarray, np.ndarray, callable]:
    """A body of revolution about x: radius r(x) = sqrt(1 - (x/2)^2) (1 + 0.4 tanh x), |x| <= 2."""
    v, f = bisolver.icosphere(level)
    x = v.copy()
    x[:, 0] *= 2.0
    x[:, 1:] *= (1.0 + 0.4 * np.tanh(x[:, 0]))[:, None]
    radius = lambda s: np.sqrt(np.clip(1 - (s / 2) ** 2, 0, None)) * (1 + 0.4 * np.tanh(s))   # noqa: E731
    return x, f, radius


def test_symmetric_shapes_have_none():
    v, f = bisolver.icosphere(3)
    assert abs(end_asymmetry(v * [2.0, 1.0, 0.8], f)) < 1e-12
    dumbbell = v * [2.0, 1.0, 1.0]
    dumbbell[:, 1:] *= (0.5 + 0.5 * dumbbell[:, [0]] ** 2 / 4)   # a waist, symmetric in x
    assert abs(end_asymmetry(dumbbell, f)) < 1e-12


def test_the_split_is_exact_and_matches_the_body_of_revolution():
    x, f, radius = _pear(5)
    c, a = long_axis(x, f)
    vp, vm = half_volumes(x, f, c, a)
    assert vp + vm == pytest.approx(enclosed_volume(x, f), rel=1e-12)
    s = np.linspace(-2, 2, 200001)
    r2 = np.pi * radius(s) ** 2
    plus, minus = np.trapezoid(r2[s >= 0], s[s >= 0]), np.trapezoid(r2[s <= 0], s[s <= 0])   # the mid-plane is x = 0
    assert end_asymmetry(x, f) == pytest.approx((plus - minus) / (plus + minus), rel=3e-3)


def test_it_does_not_depend_on_position_or_orientation():
    x, f, _ = _pear(3)
    ref = end_asymmetry(x, f)
    R = np.linalg.qr(np.random.default_rng(0).normal(size=(3, 3)))[0]
    assert abs(end_asymmetry(x @ R.T + [3.0, -1.0, 2.0], f)) == pytest.approx(abs(ref), rel=1e-10)
    assert ref > 0.3


def test_trajectories_carry_it():
    v = bisolver.make_vesicle(nu=0.9, level=2)
    traj = bisolver.simulate(v, bisolver.PlanarExtension(Ca=1.0), t_end=0.01)
    assert traj.asymmetry.shape == traj.D.shape and np.all(np.abs(traj.asymmetry) < 1e-3)
