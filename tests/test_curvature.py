"""Discrete curvature and surface operators against analytic spheres and spheroids."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bisolver.surface import curvature as C
from bisolver.surface import shapes as S
from bisolver.surface.geometry import vertex_areas, vertex_normals
from bisolver.surface.mesh import icosphere


from spheroid_meshes import order, spheroid_mesh  # noqa: E402  (tests/ is on sys.path)


@pytest.mark.parametrize("method", ["fit", "juelicher"])
def test_sphere_mean_curvature_is_one_and_converges(method):
    errs = []
    for level in (2, 3, 4):
        v, f = icosphere(level)
        errs.append(np.abs(C.mean_curvature(v, f, method=method) - 1.0).max())
    p = order(errs)
    print(f"sphere H ({method}) max errors {errs}, orders {p}")
    assert errs[-1] < 2e-3
    assert p.min() > 1.8


def test_sphere_radius_scaling():
    v, f = icosphere(3)
    H = C.mean_curvature(2.5 * v, f)
    np.testing.assert_allclose(H, 1 / 2.5, rtol=5e-3)
    K = C.gaussian_curvature(2.5 * v, f)
    np.testing.assert_allclose(K, 1 / 2.5 ** 2, rtol=2e-2)


def test_gauss_bonnet_exact_and_sphere_K():
    errs = []
    for level in (2, 3, 4):
        v, f = icosphere(level)
        K = C.gaussian_curvature(v, f)
        A = C.voronoi_areas(v, f)
        assert abs(np.sum(K * A) - 4 * np.pi) < 1e-10
        errs.append(np.abs(K - 1).max())
    print("sphere K errors", errs, "orders", order(errs))
    assert order(errs).min() > 1.8


def test_vertex_areas_sum_to_area():
    a, c = S.spheroid_semi_axes(0.65, "prolate")      # stretched: has obtuse triangles
    v, f = spheroid_mesh(3, a, c)
    from bisolver.surface.geometry import total_area, triangle_angles
    assert triangle_angles(v, f).max() > np.pi / 2
    for w in (C.vertex_area_weights(v, f), C.voronoi_areas(v, f)):
        assert abs(w.sum() - total_area(v, f)) < 1e-12
        assert w.min() > 0


def _poles_equator(v, axis):
    pole = np.argmax(v[:, axis])
    eq = np.flatnonzero(np.abs(v[:, axis]) < 1e-12)
    return pole, eq


@pytest.mark.parametrize("nu", [0.95, 0.8, 0.7])
@pytest.mark.parametrize("shape", ["prolate", "oblate"])
def test_spheroid_H_at_poles_and_equator(nu, shape):
    a, c = S.spheroid_semi_axes(nu, shape)
    v, f = spheroid_mesh(4, a, c)
    pole, eq = _poles_equator(v, 2)
    H = C.mean_curvature(v, f)
    t = S.spheroid_parameter(v, a, c)
    Hex = S.spheroid_H(t, a, c)
    # analytic values at pole and equator in closed form
    assert np.isclose(Hex[pole], c / a ** 2)
    assert np.allclose(Hex[eq], 0.5 * (a / c ** 2 + 1 / a))
    assert abs(H[pole] - Hex[pole]) < 5e-3 * Hex[pole]
    assert np.abs(H[eq] - Hex[eq]).max() < 5e-3 * Hex[eq][0]


@pytest.mark.parametrize("shape", ["prolate", "oblate"])
def test_spheroid_H_order_levels_2_to_4(shape):
    a, c = S.spheroid_semi_axes(0.8, shape)
    emax, emean = [], []
    for level in (2, 3, 4):
        v, f = spheroid_mesh(level, a, c)
        e = np.abs(C.mean_curvature(v, f) - S.spheroid_H(S.spheroid_parameter(v, a, c), a, c))
        emax.append(e.max())
        emean.append(e.mean())
    print(f"{shape} H max {emax} orders {order(emax)}; mean {emean} orders {order(emean)}")
    assert order(emax)[-1] > 2.0
    assert order(emean)[-1] > 2.0


def test_fitted_K_and_normals_on_spheroid():
    a, c = S.spheroid_semi_axes(0.85, "prolate")
    v, f = spheroid_mesh(4, a, c)
    fc = C.fitted_curvature(v, f)
    t = S.spheroid_parameter(v, a, c)
    Kex = S.spheroid_K(t, a, c)
    assert np.abs(fc.K - Kex).max() < 1e-2 * Kex.max()
    n = S.spheroid_normals(v, a, c)
    assert np.abs(np.einsum("ij,ij->i", fc.normals, n) - 1).max() < 1e-5


def test_laplace_beltrami_of_coordinates_on_sphere():
    """Delta_s x = -2 H n = -2 x on the unit sphere; L 1 = 0; C symmetric, negative semi-definite.

    The cotangent formula is only first order pointwise on the icosphere (non-regular valence
    and triangle shapes, cf. Xu 2004); measured orders 0.92, 0.98.
    """
    errs = []
    for level in (2, 3, 4):
        v, f = icosphere(level)
        L = C.laplace_beltrami_matrix(v, f)
        assert np.abs(L @ np.ones(len(v))).max() < 1e-10
        errs.append(np.abs(L @ v + 2 * v).max())
    print("Delta_s x errors", errs, "orders", order(errs))
    assert errs[-1] < 1e-2 and order(errs).min() > 0.85
    Cm = C.cotangent_weights(v, f)
    assert abs(Cm - Cm.T).max() < 1e-12
    u = np.random.default_rng(1).standard_normal(len(v))
    assert u @ (Cm @ u) < 0


def test_laplace_beltrami_of_spherical_harmonic():
    """Y = 3z^2 - 1 (l = 2) on the unit sphere: Delta_s Y = -6 Y.

    Measured: the mean error converges (order ~1.6), the max error stalls near 3 % of
    |Delta_s Y|max = 12 at a few irregular vertices (a known limit of the cotangent formula).
    """
    emax, emean = [], []
    for k in (2, 3, 4):
        v, f = icosphere(k)
        Y = 3 * v[:, 2] ** 2 - 1
        e = np.abs(C.laplace_beltrami_matrix(v, f) @ Y + 6 * Y)
        emax.append(e.max())
        emean.append(e.mean())
    print("Delta_s Y max", emax, "mean", emean, "orders", order(emean))
    assert order(emean).min() > 1.4 and emean[-1] < 0.02
    assert emax[-1] < 0.04 * 12


def test_surface_gradient_and_divergence():
    """grad_s z = e_z - z n on the unit sphere; div_s x = 2 on any closed surface."""
    errs = []
    for level in (2, 3, 4):
        v, f = icosphere(level)
        Gx, Gy, Gz = C.surface_gradient_matrices(v, f)
        g = np.stack([Gx @ v[:, 2], Gy @ v[:, 2], Gz @ v[:, 2]], axis=1)
        ex = np.array([0, 0, 1.0]) - v[:, [2]] * v
        errs.append(np.abs(g - ex).max())
        assert np.abs(Gx @ np.ones(len(v))).max() < 1e-12
    print("grad_s z errors", errs, "orders", order(errs))
    assert errs[-1] < 8e-3 and order(errs).min() > 0.9   # measured orders 1.49, 1.07
    a, c = S.spheroid_semi_axes(0.8, "oblate")
    v, f = spheroid_mesh(3, a, c)
    Gx, Gy, Gz = C.surface_gradient_matrices(v, f)
    div = Gx @ v[:, 0] + Gy @ v[:, 1] + Gz @ v[:, 2]
    np.testing.assert_allclose(div, 2.0, atol=1e-10)   # exact: P1 gradient of a linear field


def test_topology_rejects_open_mesh():
    v, f = icosphere(1)
    with pytest.raises(ValueError, match="faces"):
        C.topology(len(v), f[:-1])


@pytest.mark.parametrize("ridge", [0.0, 1e-3])
def test_numba_kernel_matches_numpy_fit(monkeypatch, ridge):
    a, c = S.spheroid_semi_axes(0.8, "prolate")
    v, f = spheroid_mesh(3, a, c)
    fast = C.fitted_curvature(v, f, ridge=ridge)
    monkeypatch.setattr(C, "_FORCE_NUMPY", True)
    ref = C.fitted_curvature(v, f, ridge=ridge)
    for x, y in ((fast.H, ref.H), (fast.K, ref.K), (fast.normals, ref.normals), (fast.laplacian_H, ref.laplacian_H)):
        assert np.abs(x - y).max() < 1e-9 * max(1.0, np.abs(y).max())


def test_fit_is_finite_on_the_coarsest_meshes():
    for level, tol in ((0, 0.5), (1, 0.2)):   # level 0: quadratic 1-ring fallback (H = 1.37)
        v, f = icosphere(level)
        fc = C.fitted_curvature(v, f)
        assert np.all(np.isfinite(fc.H)) and np.all(np.isfinite(fc.laplacian_H))
        assert np.abs(fc.H - 1).max() < tol


def test_ridge_only_changes_the_laplacian_and_is_validated():
    v, f = spheroid_mesh(3, *S.spheroid_semi_axes(0.8, "oblate"))
    plain, smooth = C.fitted_curvature(v, f), C.fitted_curvature(v, f, ridge=1e-3)
    assert np.array_equal(plain.H, smooth.H) and np.array_equal(plain.normals, smooth.normals)
    assert 0 < np.abs(plain.laplacian_H - smooth.laplacian_H).max() < 0.5 * np.abs(plain.laplacian_H).max()
    for bad in (-1e-3, 2.0, np.nan):
        with pytest.raises(ValueError, match="ridge must be in"):
            C.fitted_curvature(v, f, ridge=bad)


def _tip_jacobian_min_eig(ridge: float) -> float:
    """Smallest eigenvalue of the symmetric part of W d f_n / d z (f_n the fitted bending
    force's normal component, z normal vertex displacements) over the 0.25-ball at the tip of
    a stretched level-4 vesicle (nu 0.8, LAOE Ca 3.55 De 1 at t = 1.47, just before the
    flow reverses). Positive: every normal perturbation there is resisted by the force."""
    v = np.load(Path(__file__).parent / "data" / "level4_tip_before_reversal.npy")
    f = icosphere(4)[1]
    n0 = vertex_normals(v, f)

    def fn(x):
        fc = C.fitted_curvature(x, f, ridge=ridge)
        return 4 * fc.K * fc.H - 4 * fc.H ** 3 - 2 * fc.laplacian_H

    sel = np.flatnonzero(np.linalg.norm(v - v[np.argmin(v[:, 1])], axis=1) < 0.25)
    f0, eps = fn(v)[sel], 1e-6
    A = np.empty((len(sel), len(sel)))
    for c, j in enumerate(sel):
        x = v.copy()
        x[j] += eps * n0[j]
        A[:, c] = (fn(x)[sel] - f0) / eps
    M = vertex_areas(v, f)[sel][:, None] * A
    return float(np.linalg.eigvalsh(0.5 * (M + M.T)).min())


def test_ridge_makes_the_fitted_force_restoring_at_an_anisotropic_tip():
    """The mechanism of the level-4 tip instability (docs/solver.md): the plain fit does
    negative work on some normal perturbation at the tip (measured -147), the ridge 1e-3
    does not (+49)."""
    assert _tip_jacobian_min_eig(0.0) < -50.0
    assert _tip_jacobian_min_eig(1e-3) > 10.0
