"""Helfrich energy and bending force against analytic spheres/spheroids and the energy itself."""
from __future__ import annotations

import numpy as np
import pytest

from bisolver.surface import curvature as C
from bisolver.surface import helfrich as Hf
from bisolver.surface import shapes as S
from bisolver.surface.mesh import icosphere


from spheroid_meshes import order, spheroid_mesh  # noqa: E402  (tests/ is on sys.path)


def test_gradient_matches_finite_differences_of_energy():
    v, f = icosphere(2)
    rng = np.random.default_rng(0)
    v = v * np.array([1.3, 1.0, 0.8]) + 0.02 * rng.standard_normal(v.shape)
    W, g = Hf.energy_and_gradient(v, f)
    assert np.isclose(W, Hf.bending_energy(v, f))
    eps = 1e-6
    for i in rng.choice(len(v), 15, replace=False):
        for d in range(3):
            vp, vm = v.copy(), v.copy()
            vp[i, d] += eps
            vm[i, d] -= eps
            fd = (Hf.bending_energy(vp, f) - Hf.bending_energy(vm, f)) / (2 * eps)
            assert abs(fd - g[i, d]) < 1e-6 * np.abs(g).max()


def test_gradient_invariances():
    """W is translation, rotation and scale invariant: sum g = 0, sum x x g = 0, sum x.g = 0."""
    a, c = S.spheroid_semi_axes(0.8, "prolate")
    v, f = spheroid_mesh(3, a, c)
    v = v + np.array([0.3, -0.2, 0.1])
    g = Hf.energy_gradient(v, f)
    s = np.abs(g).max()
    assert np.abs(g.sum(axis=0)).max() < 1e-10 * s * len(v)
    assert np.abs(np.cross(v, g).sum(axis=0)).max() < 1e-9 * s * len(v)
    assert abs(np.sum((v - v.mean(0)) * g)) < 1e-9 * s * len(v)
    assert np.isclose(Hf.bending_energy(3 * v, f), Hf.bending_energy(v, f), rtol=1e-12)


def test_sphere_energy_converges_to_8pi():
    errs = [abs(Hf.bending_energy(*icosphere(k)) - 8 * np.pi) for k in (2, 3, 4)]
    print("sphere W errors", errs, "orders", order(errs))
    assert errs[-1] < 2e-3 * 8 * np.pi
    assert order(errs).min() > 1.9


@pytest.mark.parametrize("nu", [0.95, 0.8, 0.7])
@pytest.mark.parametrize("shape", ["prolate", "oblate"])
def test_spheroid_energy_against_quadrature(nu, shape):
    a, c = S.spheroid_semi_axes(nu, shape)
    Wex = S.spheroid_bending_energy(a, c)
    assert np.isclose(S.spheroid_bending_energy(a, c, n=800), Wex, rtol=1e-12)
    errs = [abs(Hf.bending_energy(*spheroid_mesh(k, a, c)) - Wex) / Wex for k in (2, 3, 4)]
    print(f"{shape} nu={nu} W/8pi={Wex / 8 / np.pi:.5f} rel errors {errs} orders {order(errs)}")
    assert errs[-1] < 4e-3
    assert order(errs)[-1] > 1.8


def test_sphere_energy_quadrature_is_8pi():
    assert np.isclose(S.spheroid_bending_energy(1.7, 1.7), 8 * np.pi, rtol=1e-13)


def _force_errors(a, c, levels, method="fit"):
    emax, emean = [], []
    for k in levels:
        v, f = spheroid_mesh(k, a, c)
        fb = Hf.bending_force_density(v, f, method=method)
        fex = S.spheroid_bending_force(v, a, c)
        e = np.linalg.norm(fb - fex, axis=1) / np.abs(fex).max()
        emax.append(e.max())
        emean.append(e.mean())
    return emax, emean


@pytest.mark.parametrize("shape", ["prolate", "oblate"])
def test_spheroid_force_order_levels_2_to_4(shape):
    a, c = S.spheroid_semi_axes(0.8, shape)
    emax, emean = _force_errors(a, c, (2, 3, 4))
    print(f"{shape} f_b max {emax} orders {order(emax)}; mean {emean} orders {order(emean)}")
    assert order(emax)[-1] >= 1.0
    assert order(emean)[-1] >= 2.0
    assert emax[-1] < 0.05 and emean[-1] < 5e-3


@pytest.mark.slow
@pytest.mark.parametrize("shape", ["prolate", "oblate"])
def test_spheroid_force_order_levels_2_to_5(shape):
    a, c = S.spheroid_semi_axes(0.8, shape)
    emax, emean = _force_errors(a, c, (2, 3, 4, 5))
    print(f"{shape} f_b max {emax} orders {order(emax)}; mean {emean} orders {order(emean)}")
    assert order(emax).min() >= 1.0
    assert order(emean)[1:].min() >= 1.9      # measured 2.42, 2.13 (prolate); 2.71, 1.98 (oblate)


def test_sphere_force_vanishes():
    errs = [np.abs(Hf.bending_force_density(*icosphere(k))).max() for k in (2, 3, 4)]
    print("sphere |f_b| max", errs, "orders", order(errs))
    assert errs[-1] < 0.02 and order(errs).min() > 1.5


def test_force_scales_as_inverse_cube():
    v, f = icosphere(3)
    v = v * np.array([1.2, 0.9, 0.9])
    np.testing.assert_allclose(Hf.bending_force_density(2 * v, f), Hf.bending_force_density(v, f) / 8, rtol=1e-8, atol=1e-12)


def test_force_sign_poles_of_prolate():
    """[[f]]_b = +dW/dX points outward at the poles of a prolate: W grows if the poles move out."""
    a, c = S.spheroid_semi_axes(0.8, "prolate")
    v, f = spheroid_mesh(3, a, c)
    pole = np.argmax(v[:, 2])
    fb = Hf.bending_force_density(v, f)
    assert fb[pole, 2] > 0
    assert Hf.energy_gradient(v, f)[pole, 2] > 0
    # the analytic (paper's) formula (4KH - 4H^3 - 2 Delta_s H) n agrees in sign
    assert S.spheroid_bending_force(v[[pole]], a, c)[0, 2] > 0


@pytest.mark.parametrize("shape", ["prolate", "oblate"])
def test_fit_force_is_the_variation_of_the_energy_weakly(shape):
    """dW/de along a smooth displacement phi equals int [[f]]_b . phi dA (to discretisation error)."""
    a, c = S.spheroid_semi_axes(0.8, shape)
    errs = []
    for k in (2, 3, 4):
        v, f = spheroid_mesh(k, a, c)
        phi = np.stack([v[:, 0] * v[:, 2], 0.5 * v[:, 1] ** 2, np.sin(v[:, 2])], axis=1)
        eps = 1e-5
        dW = (Hf.bending_energy(v + eps * phi, f) - Hf.bending_energy(v - eps * phi, f)) / (2 * eps)
        fb = Hf.bending_force_density(v, f)
        A = C.vertex_area_weights(v, f)
        errs.append(abs(np.sum(A[:, None] * fb * phi) - dW) / abs(dW))
    print(f"{shape} weak consistency errors {errs} orders {order(errs)}")
    # two different discretisations (Juelicher energy, fitted force): their mismatch shrinks
    # measured: prolate 0.70, 0.15, 0.029; oblate 0.006, 0.011, 0.0046
    assert errs[-1] < 0.04 and errs[-1] < errs[-2] / 2


def test_variational_force_method_and_bad_method():
    v, f = icosphere(2)
    g = Hf.energy_gradient(v, f)
    np.testing.assert_allclose(Hf.bending_force_density(v, f, method="variational"),
                               g / C.vertex_area_weights(v, f)[:, None])
    with pytest.raises(ValueError, match="method"):
        Hf.bending_force_density(v, f, method="cotan")
