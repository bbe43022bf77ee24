"""Stresslet (paper's formula): rigid-sphere value S = 5E/Ca from the analytic traction and
from the boundary-integral solve, the velocity term, and the normalisation."""
import numpy as np
import pytest

from bisolver import icosphere
from bisolver.surface.curvature import vertex_area_weights
from bisolver.surface.geometry import enclosed_volume, vertex_normals
from bisolver.bie.layer_potentials import assemble_layers
from bisolver.bie.stresslet import normal_stress_differences, stresslet_coefficient, stresslet_tensor

E = np.diag([1.0, -1.0, 0.0])


@pytest.mark.parametrize("lam", [0.1, 1.0, 10.0])
def test_rigid_sphere_stresslet_from_boundary_integral(lam):
    """Inextensible sphere that cannot deform (u = 0 on S): the traction solves
    S [[f]] = u_inf, and S~/V = 5 E for every lam (the velocity term vanishes).
    With grad u = Ca diag(1, -1, 0), S = S~/(Ca V) = 5 diag(1, -1, 0): N1 = 10, N2 = -5,
    within 1 % at level 3."""
    Ca = 3.0
    v, f = icosphere(3)
    Smat, _ = assemble_layers(v, f, False)
    uinf = v @ (Ca * E).T
    traction = np.linalg.solve(Smat, uinf.reshape(-1)).reshape(-1, 3)
    w = vertex_area_weights(v, f)
    St = stresslet_tensor(v, w, traction, np.zeros_like(v), vertex_normals(v, f), lam)
    S = stresslet_coefficient(St, Ca, enclosed_volume(v, f))
    N1, N2 = normal_stress_differences(S)
    assert abs(N1 / 10 - 1) < 0.01 and abs(N2 / -5 - 1) < 0.01
    assert abs(S[0, 1]) < 1e-6 and abs(S[2, 2]) < 0.02


def test_analytic_traction_and_velocity_terms():
    """Traction 5 E n on the unit sphere gives S~ = 5 E V (int n_i n_j dA = 4 pi/3 delta);
    a surface velocity E x adds -(1 - lam) 2 E (4 pi / 3)."""
    v, f = icosphere(3)
    n = v / np.linalg.norm(v, axis=1)[:, None]
    w = vertex_area_weights(v, f)
    V = 4 * np.pi / 3
    St = stresslet_tensor(v, w, 5 * n @ E.T, np.zeros_like(v), n, 1.0)
    assert np.allclose(St / V, 5 * E, atol=0.05)  # 1 % of 5: vertex quadrature on the polyhedron
    lam = 0.25
    St2 = stresslet_tensor(v, w, np.zeros_like(v), v @ E.T, n, lam)
    assert np.allclose(St2 / V, -(1 - lam) * 2 * E, atol=0.015)
    # symmetric, and independent of a translation of the vesicle
    St3 = stresslet_tensor(v + [0.3, -1.0, 2.0], w, 5 * n @ E.T, np.zeros_like(v), n, 1.0)
    assert np.allclose(St3, St, atol=1e-12) and np.allclose(St, St.T)


def test_normalisation_rejects_bad_Ca():
    with pytest.raises(ValueError, match="Ca"):
        stresslet_coefficient(np.eye(3), 0.0, 1.0)
