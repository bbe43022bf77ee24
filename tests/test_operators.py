"""Single and double layer on closed meshes: sphere solutions of Stokes flow, integral
identities on the surface, mesh convergence and the deflated GMRES solve."""
import numpy as np
import pytest

from bisolver import icosphere
from bisolver.surface.geometry import vertex_normals
from bisolver.bie.layer_potentials import DeflatedDoubleLayer, assemble_layers, rigid_modes
from bisolver.surface.geometry import vertex_areas

E = np.diag([1.0, -1.0, 0.0])


def _sphere(level):
    v, f = icosphere(level)
    S, K = assemble_layers(v, f, True)
    return v, f, S, K


@pytest.fixture(scope="module")
def sphere3():
    return _sphere(3)


@pytest.fixture(scope="module")
def ellipsoid3():
    v, f = icosphere(3)
    v = v * np.array([1.3, 1.0, 0.75])
    S, K = assemble_layers(v, f, True)
    return v, f, S, K


def test_single_layer_translating_sphere(sphere3):
    """Uniform traction e on the unit sphere: total force 4 pi e, velocity F/(6 pi) = 2/3 e."""
    v, f, S, _ = sphere3
    u = (S @ np.tile([1.0, 0.0, 0.0], len(v))).reshape(-1, 3)
    assert np.abs(u - [2.0 / 3.0, 0, 0]).max() < 0.005 * 2 / 3


def test_single_layer_rigid_sphere_in_strain_and_order():
    """Traction 5 E.n of a rigid sphere in strain E: (1/8pi) int G . 5E n dA = E x on S.
    Error O(h^2): observed order between levels 2 and 3 above 1.5."""
    errs = []
    for level in (2, 3):
        v, f = icosphere(level)
        S, _ = assemble_layers(v, f, False)
        n = vertex_normals(v, f)
        u = (S @ (5 * n @ E.T).reshape(-1)).reshape(-1, 3)
        errs.append(np.abs(u - v @ E.T).max())
    assert errs[1] < 0.005
    assert np.log2(errs[0] / errs[1]) > 1.5


def test_single_layer_of_normal_vanishes(sphere3, ellipsoid3):
    """int G . n dA = 0 on the surface, for the sphere and a tri-axial ellipsoid."""
    for v, f, S, _ in (sphere3, ellipsoid3):
        n = vertex_normals(v, f)
        scale = np.abs(S @ np.tile([1.0, 0, 0], len(v))).max()
        assert np.abs(S @ n.reshape(-1)).max() < 2e-3 * scale


def _diag_blocks(K):
    return np.array([K[3 * i:3 * i + 3, 3 * i:3 * i + 3] for i in range(K.shape[0] // 3)])


def test_double_layer_principal_value_and_rigid_modes(ellipsoid3):
    """On the surface (1/8pi) PV int T.n dA = -I/2. K_ii = -(discrete PV + I/2), so the
    diagonal blocks measure the error of the discrete PV integral; it is O(h) on flat
    elements (the triangles at the target miss the curvature term ~ kappa h), which is why
    the operator uses singularity subtraction. Rigid motions: eigenvalue -1/2."""
    v, f, _, K = ellipsoid3
    err3 = np.abs(_diag_blocks(K)).mean()
    v2, f2 = icosphere(2)
    v2 = v2 * np.array([1.3, 1.0, 0.75])
    err2 = np.abs(_diag_blocks(assemble_layers(v2, f2, True)[1])).mean()
    assert err3 < 0.03
    assert np.log2(err2 / err3) > 0.9
    w = vertex_areas(v, f)
    Psi = rigid_modes(v, w)
    for k in range(6):
        psi = Psi[:, k]
        assert np.abs(K @ psi + 0.5 * psi).max() < 0.01 * np.abs(psi).max()
    # a non-rigid field is not an eigenfunction
    strain = (v @ E.T).reshape(-1)
    assert np.abs(K @ strain + 0.5 * strain).max() > 0.1


def _smooth_sphere_double_layer_of_strain(x0):
    """(1/8pi) int (E x) . T . n dA at x0 = e_x on the exact unit sphere by polar Gauss
    quadrature about x0 (on a sphere x~ . n = r^2/2, so the integrand is O(1/r))."""
    th, wt = np.polynomial.legendre.leggauss(120)
    th, wt = (th + 1) * np.pi / 2, wt * np.pi / 2
    ph = np.linspace(0, 2 * np.pi, 160, endpoint=False)
    T, P = np.meshgrid(th, ph, indexing="ij")
    W = np.outer(wt, np.full(len(ph), 2 * np.pi / len(ph))) * np.sin(T)
    x = np.stack([np.cos(T), np.sin(T) * np.cos(P), np.sin(T) * np.sin(P)], -1)
    xt = x - x0
    r = np.linalg.norm(xt, axis=-1)
    val = -(3 / (8 * np.pi)) * np.einsum("...i,...i,...j->...j", x @ E.T, xt, xt) / r[..., None] ** 3
    return (val * W[..., None]).sum((0, 1))


def test_double_layer_sphere_strain_eigenvalue(sphere3):
    """On a sphere u = E.x is an eigenfunction of K; the eigenvalue, from an independent
    polar quadrature of the exact sphere, is -1/10. The discrete one is within 3% at level 3."""
    exact = _smooth_sphere_double_layer_of_strain(np.array([1.0, 0.0, 0.0]))
    assert np.allclose(exact, [-0.1, 0.0, 0.0], atol=1e-6)
    v, f, _, K = sphere3
    u = (v @ E.T).reshape(-1)
    Ku = K @ u
    c = np.dot(Ku, u) / np.dot(u, u)
    assert abs(c + 0.1) < 0.003
    assert np.abs(Ku - c * u).max() < 0.01


@pytest.mark.parametrize("lam", [0.1, 1.0, 10.0])
def test_deflated_gmres_matches_direct_and_bounded(ellipsoid3, lam):
    v, f, S, K = ellipsoid3
    n = vertex_normals(v, f)
    rng = np.random.default_rng(0)
    # zero-flux right-hand side: a single-layer velocity plus a rigid motion
    b = S @ (rng.normal(size=(len(v), 3)) * 0.1 + n @ E.T).reshape(-1)
    b += np.tile([0.2, 0, 0], len(v))
    L = 0.5 * (1 + lam) * np.eye(len(b)) - (1 - lam) * K
    u_direct = np.linalg.solve(L, b)
    op = DeflatedDoubleLayer(K, lam, v, f)
    u, its = op.solve(b, rtol=1e-10)
    assert np.abs(u - u_direct).max() < 2e-3 * np.abs(u_direct).max()
    assert its <= 40


def test_single_precision_single_layer_matches_double(ellipsoid3):
    """S stored in float32: every entry computed in double and rounded, so S differs from
    the double one by no more than a few float32 roundings of the largest entry, and S f
    for a smooth f by far less than the quadrature error (~1e-3)."""
    v, f, S, _ = ellipsoid3
    S32, K = assemble_layers(v, f, False, single_layer_dtype=np.float32)
    assert S32.dtype == np.float32 and K is None
    assert np.abs(S32 - S).max() < 4 * 6e-8 * np.abs(S).max()
    traction = np.tile([1.0, -0.5, 0.25], len(v)) * np.repeat(1.0 + v[:, 0] ** 2, 3)
    u64, u32 = S @ traction, S32.astype(np.float64) @ traction
    assert np.abs(u32 - u64).max() < 1e-6 * np.abs(u64).max()
    with pytest.raises(ValueError, match="single_layer_dtype"):
        assemble_layers(v, f, False, single_layer_dtype=np.float16)
