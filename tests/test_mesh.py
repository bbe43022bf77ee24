"""Icosphere meshes: counts, closedness, orientation, vertices on the sphere."""
from __future__ import annotations

import numpy as np
import pytest

from bisolver.surface.geometry import enclosed_volume, face_vectors
from bisolver.surface.mesh import edges_of, euler_characteristic, icosphere, vertex_neighbours


@pytest.mark.parametrize("level", range(0, 5))
def test_counts_closed_outward(level):
    v, f = icosphere(level)
    assert len(v) == 10 * 4 ** level + 2 and len(f) == 20 * 4 ** level
    assert euler_characteristic(len(v), f) == 2
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-14)
    # outward: each face normal points away from the origin
    c = v[f].mean(axis=1)
    assert np.all(np.einsum("ij,ij->i", face_vectors(v, f), c) > 0)
    assert enclosed_volume(v, f) > 0
    # every edge shared by exactly two faces
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert np.all(counts == 2) and len(edges_of(f)) == len(v) + len(f) - 2


def test_axis_points_are_vertices_and_valence():
    v, f = icosphere(3)
    for axis in np.eye(3):
        assert np.min(np.linalg.norm(v - axis, axis=1)) < 1e-14
    val = np.array([len(n) for n in vertex_neighbours(len(v), f)])
    assert (val == 5).sum() == 12 and set(val) == {5, 6}


def test_returns_copies_and_rejects_bad_level():
    v, _ = icosphere(1)
    v[:] = 0
    assert np.linalg.norm(icosphere(1)[0], axis=1).min() > 0.99
    with pytest.raises(ValueError, match="level"):
        icosphere(-1)
    with pytest.raises(TypeError, match="level"):
        icosphere(1.5)


def test_edges_of_lists_each_edge_once_in_lexicographic_order():
    """edges_of keys each edge by one integer; it must give what np.unique(..., axis=0) gives,
    also for a numbering that is not the icosphere's and for int32 faces."""
    v, f = icosphere(3)
    perm = np.random.default_rng(4).permutation(len(v))
    for faces in (f, perm[f].astype(np.int32)):
        e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
        got = edges_of(faces)
        assert got.dtype == faces.dtype
        np.testing.assert_array_equal(got, np.unique(e, axis=0))
