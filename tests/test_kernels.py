"""Stokes kernels: symmetry, numba/numpy agreement, and the integral identities on closed
surfaces (off-surface points, integrated with a fine regular rule on a level-3 sphere)."""
import numpy as np
import pytest

from bisolver import icosphere
from bisolver.surface.geometry import face_areas, face_normals
from bisolver.bie.kernels import stokeslet, stokeslet_nb, stresslet, stresslet_dot_n, stresslet_n_nb
from bisolver.bie.quadrature import subdivided_rule


def _surface_points(level=3, sub=1):
    v, f = icosphere(level)
    bary, w = subdivided_rule(sub, 5)
    pts = np.einsum("qk,mkd->mqd", bary, v[f]).reshape(-1, 3)
    wts = (face_areas(v, f)[:, None] * w[None, :]).reshape(-1)
    nrm = np.repeat(face_normals(v, f), len(w), axis=0)
    return pts, wts, nrm


def test_kernels_symmetric_and_numba_agrees():
    rng = np.random.default_rng(1)
    x = rng.normal(size=(5, 3))
    n = rng.normal(size=(5, 3))
    G = stokeslet(x)
    T = stresslet(x)
    assert np.allclose(G, np.swapaxes(G, -1, -2))
    assert np.allclose(T, np.transpose(T, (0, 2, 1, 3))) and np.allclose(T, np.transpose(T, (0, 3, 2, 1)))
    Tn = stresslet_dot_n(x, n)
    assert np.allclose(Tn, np.einsum("pijk,pk->pij", T, n))
    idx = [(0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2)]
    for p in range(5):
        g = stokeslet_nb(*x[p])
        t = stresslet_n_nb(*x[p], *n[p])
        assert np.allclose(g, [G[p][i] for i in idx])
        assert np.allclose(t, [Tn[p][i] for i in idx])


@pytest.mark.parametrize("x0", [[0.0, 0.0, 0.0], [0.3, -0.2, 0.1], [1.7, 0.4, -0.5]])
def test_stokeslet_flux_vanishes(x0):
    pts, w, n = _surface_points()
    flux = np.einsum("p,pij,pj->i", w, stokeslet(pts - np.array(x0)), n)
    assert np.abs(flux).max() < 2e-3


@pytest.mark.parametrize("x0, inside", [([0.0, 0.0, 0.0], True), ([0.3, -0.2, 0.1], True),
                                        ([1.7, 0.4, -0.5], False), ([0.0, 0.0, 2.5], False)])
def test_double_layer_identity_off_surface(x0, inside):
    """(1/8 pi) int T_ijk n_k dA = -delta_ij inside, 0 outside (sign of the paper's kernel)."""
    pts, w, n = _surface_points()
    m = np.einsum("p,pij->ij", w, stresslet_dot_n(pts - np.array(x0), n)) / (8 * np.pi)
    expected = -np.eye(3) if inside else np.zeros((3, 3))
    assert np.abs(m - expected).max() < 5e-3
