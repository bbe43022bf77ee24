"""Imposed flows: the paper's LAOE gradient, signs and validation."""
import numpy as np
import pytest

import bisolver
from bisolver.dynamics.flows import NoFlow


def test_laoe_gradient_and_sign_convention():
    f = bisolver.LAOE(Ca=28.8, De=6.4)
    t = 0.25 / 6.4  # quarter period: sin = 1, x fully compressional
    g = f.grad(t)
    assert g[0, 0] == pytest.approx(-28.8) and g[1, 1] == pytest.approx(28.8)
    assert np.trace(g) == pytest.approx(0.0, abs=1e-12)
    assert f.Ca_x(t) == pytest.approx(-28.8)
    assert f.period == pytest.approx(1 / 6.4)
    x = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(f.velocity(x, t), [[-28.8, 57.6, 0.0]])


def test_planar_extension_and_custom_flow():
    p = bisolver.PlanarExtension(Ca=5.0)
    np.testing.assert_allclose(p.grad(0.3), np.diag([5.0, -5.0, 0.0]))
    assert p.Ca_x(1.0) == 5.0
    g = bisolver.LinearFlow.from_function(lambda t: np.diag([2 * t, -2 * t, 0.0]), Ca=2.0)
    assert g.Ca_x(1.5) == pytest.approx(3.0)
    assert NoFlow().Ca_x(1.0) == 0.0


@pytest.mark.parametrize("kwargs, name", [({"Ca": -1, "De": 1}, "Ca"), ({"Ca": 1, "De": 0}, "De"),
                                          ({"Ca": float("nan"), "De": 1}, "Ca")])
def test_bad_flow_parameters_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        bisolver.LAOE(**kwargs)


def test_compressible_gradient_rejected():
    g = bisolver.LinearFlow.from_function(lambda t: np.eye(3))
    with pytest.raises(ValueError, match="traceless"):
        g.grad(0.0)
