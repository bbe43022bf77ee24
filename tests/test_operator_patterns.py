"""Fixed-pattern assembly of the surface operators against the COO constructions of ``curvature``."""
import numpy as np
import scipy.sparse as sp

from bisolver.surface.curvature import laplace_beltrami_matrix, surface_gradient_matrices
from bisolver.surface.geometry import vertex_areas
from bisolver.bie.membrane_operators import membrane_operators
from bisolver.surface.mesh import icosphere
from bisolver.surface.differential_operators import surface_pattern


def _rel(A, B) -> float:
    return abs(A - B).max() / abs(A).max()


def test_patterned_operators_equal_the_reference_constructions():
    v, f = icosphere(3)
    rng = np.random.default_rng(7)
    v = v * np.array([1.4, 0.9, 0.8]) + 0.01 * rng.normal(size=v.shape)   # anisotropic, irregular
    N = len(v)
    ops = membrane_operators(v, f)
    Gx, Gy, Gz = surface_gradient_matrices(v, f)
    G = [g.tocoo() for g in (Gx, Gy, Gz)]
    div = sp.csr_matrix((np.concatenate([g.data for g in G]),
                         (np.concatenate([g.row for g in G]), np.concatenate([3 * g.col + d for d, g in enumerate(G)]))),
                        shape=(N, 3 * N))
    grad = sp.csr_matrix((np.concatenate([g.data for g in G]),
                          (np.concatenate([3 * g.row + d for d, g in enumerate(G)]), np.concatenate([g.col for g in G]))),
                         shape=(3 * N, N))
    w = vertex_areas(v, f)
    T = sp.diags(1.0 / np.repeat(w, 3)) @ div.T @ sp.diags(w)
    Lap = laplace_beltrami_matrix(v, f)
    n = ops.normals
    L = Lap.tocoo()
    nn = np.einsum("kd,kd->k", n[L.row], n[L.col])
    n_lap = sp.csr_matrix((((L.data * nn)[:, None] * n[L.col]).reshape(-1),
                           (np.repeat(L.row, 3), (3 * L.col[:, None] + np.arange(3)).reshape(-1))), shape=(N, 3 * N))
    for name, ref in (("div", div), ("grad", grad), ("T", T), ("lap", Lap), ("n_lap", n_lap), ("V", Lap @ n_lap)):
        got = getattr(ops, name)
        assert got.shape == ref.shape and (got.has_sorted_indices or name == "V")
        assert _rel(ref, got) < 1e-14, name
    assert np.abs(ops.weights - w).max() < 1e-15
    # the adjoint identity <T s, u>_W = <s, div u>_W holds to round-off
    s, u = rng.normal(size=N), rng.normal(size=3 * N)
    assert abs(np.dot(np.repeat(w, 3) * (ops.T @ s), u) - np.dot(w * s, ops.div @ u)) < 1e-12


def test_pattern_is_cached_per_triangulation():
    v, f = icosphere(2)
    assert surface_pattern(len(v), f) is surface_pattern(len(v), f.copy())
    assert surface_pattern(len(v), f) is not surface_pattern(len(v), f[:, [0, 2, 1]])
