"""Tension and inextensibility: discrete operator identities, the constraint after a solve,
the quasi-spherical deformation rate of a sphere, and GMRES for lam != 1."""
import numpy as np
import pytest

from bisolver import icosphere
from bisolver.bie.dense import dense_times_sparse
from bisolver.bie.factorization import LAGGED_RTOL
from bisolver.bie.membrane_operators import membrane_operators, tension_traction
from bisolver.bie.membrane_solver import MembraneSolver, membrane_solver
from bisolver.bie.layer_potentials import assemble_layers, rigid_modes

E = np.diag([1.0, -1.0, 0.0])


@pytest.fixture(scope="module")
def sphere3():
    v, f = icosphere(3)
    S, K = assemble_layers(v, f, True)
    return v, f, S, K, membrane_operators(v, f)


@pytest.fixture(scope="module")
def ellipsoid3():
    v, f = icosphere(3)
    v = v * np.array([1.25, 1.0, 0.8])
    S, K = assemble_layers(v, f, True)
    return v, f, S, K, membrane_operators(v, f)


def test_operators_identities(ellipsoid3):
    v, f, S, _, ops = ellipsoid3
    # div of rigid motions vanishes; a constant tension gives the Laplace traction 2 H sigma n
    # (T = W^-1 div^T W, the discrete adjoint of div, approximates it to O(h))
    Psi = rigid_modes(v, ops.weights)
    assert np.abs(ops.div @ Psi).max() < 1e-10
    ft = tension_traction(ops, np.ones(len(v)))
    lap = 2 * ops.H[:, None] * ops.normals
    assert np.sum(ops.weights * np.linalg.norm(ft - lap, axis=1)) < 0.05 * np.sum(ops.weights * np.linalg.norm(lap, axis=1))
    pw = membrane_operators(v, f, "pointwise")
    assert np.allclose(tension_traction(pw, np.ones(len(v))), lap)
    # T is the adjoint of div in the area-weighted inner product (exactly, by construction;
    # for the pointwise operator to O(h): integration by parts)
    rng = np.random.default_rng(2)
    sig = np.sin(2 * v[:, 0]) + v[:, 1] * v[:, 2]
    u = np.stack([np.cos(v[:, 1]), v[:, 0] * v[:, 2], np.sin(v[:, 2])], 1)
    w = ops.weights
    lhs = np.sum(w[:, None] * tension_traction(ops, sig) * u)
    rhs = np.sum(w * sig * (ops.div @ u.reshape(-1)))
    assert abs(lhs - rhs) < 1e-12 * abs(rhs)
    lhs_pw = np.sum(w[:, None] * tension_traction(pw, sig) * u)
    assert abs(lhs_pw - rhs) < 0.03 * abs(rhs)
    # the numba dense x sparse product agrees with scipy
    A = rng.normal(size=(7, 3 * len(v)))
    assert np.allclose(dense_times_sparse(A, ops.T), (ops.T.T @ A.T).T)


@pytest.mark.parametrize("lam", [0.1, 1.0, 10.0])
def test_sphere_deformation_rate_matches_quasi_spherical_theory(sphere3, lam):
    """A sphere (no excess area) in planar extension Ca: the local constraint div_s u = 0
    allows an l = 2 deformation at first order, with dD/dt = 60 Ca / (32 + 23 lam)
    (Vlahovska & Gracia 2007; the paper's D(t) of the quasi-spherical section at D = 0:
    d/dt of its exponent at A = 0). D = (lx - ly)/(lx + ly) so dD/dt = (u_x(e_x) - u_y(e_y))/2.
    The constraint must hold after the solve."""
    v, f, S, K, ops = sphere3
    Ca = 2.0
    solver = membrane_solver(S, K if lam != 1.0 else None, lam, ops, v)
    sol = solver.solve(v @ (Ca * E).T, np.zeros_like(v))
    ix, iy = np.argmax(v[:, 0]), np.argmax(v[:, 1])
    rate = 0.5 * (sol.u[ix, 0] - sol.u[iy, 1])
    expected = 60.0 * Ca / (32.0 + 23.0 * lam)
    assert abs(rate / expected - 1) < 0.02
    assert np.abs(ops.div @ sol.u.reshape(-1)).max() < 1e-8 * Ca
    if lam != 1.0:
        assert sol.iterations <= 15


@pytest.mark.parametrize("lam", [0.1, 10.0])
def test_gmres_agrees_with_direct_solve(ellipsoid3, lam):
    """Right-preconditioned GMRES equals a dense direct solve of the full saddle-point system
    (L u + S T sigma = b, div u = 0) on an ellipsoid with bending, without deflation; with
    Wielandt deflation it equals the direct solve of the deflated system plus recovery. The
    two differ only by the discretisation error of the (near-singular for lam -> 0) volume
    flux mode, which deflation keeps from being amplified by 1/lam."""
    from bisolver.surface.helfrich import bending_force_density
    v, f, S, K, ops = ellipsoid3
    fb = bending_force_density(v, f)
    uinf = v @ (3.0 * E).T
    N = len(v)
    L = 0.5 * (1 + lam) * np.eye(3 * N) - (1 - lam) * K
    A = np.block([[L, S @ ops.T.toarray()], [ops.div.toarray(), np.zeros((N, N))]])
    b = np.concatenate([uinf.reshape(-1) - S @ fb.reshape(-1), np.zeros(N)])
    u_direct = np.linalg.solve(A, b)[:3 * N].reshape(-1, 3)
    plain = membrane_solver(S, K, lam, ops, v, deflate=False, volume_border=False).solve(uinf, fb)
    assert np.abs(plain.u - u_direct).max() < 1e-6 * np.abs(u_direct).max()
    assert plain.iterations <= 20
    ms = membrane_solver(S, K, lam, ops, v, deflate=True, volume_border=False)
    defl = ms.solve(uinf, fb)
    mu = ms.mu
    dfl = ms.deflation
    w3 = dfl.w3
    D = (mu - 1) * dfl.Psi @ (dfl.Psi.T * w3) + (mu - lam) * np.outer(dfl.nu, dfl.nu * w3)
    A2 = A.copy()
    A2[:3 * N, :3 * N] += D
    up = np.linalg.solve(A2, b)[:3 * N]
    u2 = (up + (mu - 1) * dfl.Psi @ (dfl.Psi.T @ (w3 * up))).reshape(-1, 3)
    assert np.abs(defl.u - u2).max() < 1e-6 * np.abs(u2).max()
    assert defl.iterations <= 20
    assert np.abs(defl.u - plain.u).max() < 0.06 * np.abs(u_direct).max()


def test_volume_bordering_makes_the_flux_vanish(ellipsoid3):
    """S n = 0 holds only to discretisation error, so the raw solve leaks volume; the bordered
    solve (a uniform normal velocity fixed by the discrete volume rate) has zero flux and
    still satisfies div_s u = 0."""
    from bisolver.surface.helfrich import bending_force_density
    v, f, S, _, ops = ellipsoid3
    fb = bending_force_density(v, f)
    raw = MembraneSolver(S, None, 1.0, ops, v, volume_border=False).solve(v @ E.T, fb)
    bor = MembraneSolver(S, None, 1.0, ops, v).solve(v @ E.T, fb)
    q = ops.flux
    scale = np.sum(np.abs(q)) * np.abs(raw.u).max()
    assert abs(np.dot(q, raw.u.reshape(-1))) > 1e-4 * scale
    assert abs(np.dot(q, bor.u.reshape(-1))) < 1e-12 * scale
    assert np.abs(ops.div @ bor.u.reshape(-1)).max() < 1e-8
    assert np.abs(bor.u - raw.u).max() < 0.05 * np.abs(raw.u).max()


def test_the_volume_row_matches_how_the_vertices_move(ellipsoid3):
    """The bordered solve zeroes q . u; q must be the volume rate of the motion the stepper
    makes. Moving the vertices by dt u (material motion) with q = dV/dX leaves a volume change
    of second order in dt; with the normal-motion row (q_i = (dV/dX_i . n_i) n_i) the fitted
    normals' tilt against the polyhedron makes it first order. Moving by dt (u . n) n, the
    normal row gives second order."""
    from bisolver.surface.geometry import enclosed_volume
    from bisolver.surface.helfrich import bending_force_density
    v, f, S, _, ops = ellipsoid3
    fb = bending_force_density(v, f)
    V0 = enclosed_volume(v, f)

    def order(volume_flux, motion):
        o = membrane_operators(v, f, volume_flux=volume_flux)
        u = MembraneSolver(S, None, 1.0, o, v).solve(v @ E.T, fb).u
        if motion == "normal":
            u = np.einsum("ij,ij->i", u, o.normals)[:, None] * o.normals
        dV = [abs(enclosed_volume(v + dt * u, f) / V0 - 1) for dt in (2e-5, 1e-5)]   # where O(dt) shows
        return np.log2(dV[0] / dV[1])
    assert order("material", "material") > 1.8
    assert order("normal", "material") < 1.3
    assert order("normal", "normal") > 1.8
    with pytest.raises(ValueError, match="volume_flux"):
        membrane_operators(v, f, volume_flux="lagrangian")


@pytest.mark.parametrize("dt", [0.0, 1e-3])
def test_bordered_solve_equals_raw_solve_plus_flux_response(ellipsoid3, dt):
    """For lam = 1 the volume border is eliminated inside the one reduced solve; it must give
    the velocity of the two-solve construction u = u_raw + c u_1 (u_1: response to mu n), both
    with a fresh LU and with the LU of another shape preconditioning GMRES."""
    from bisolver.surface.helfrich import bending_force_density
    from bisolver.bie.layer_potentials import single_layer_matrix
    v, f, S, _, ops = ellipsoid3
    fb = bending_force_density(v, f)
    raw_solver = MembraneSolver(S, None, 1.0, ops, v, dt, volume_border=False)
    raw = raw_solver.solve(v @ E.T, fb)
    u1, _ = raw_solver._flux_response()
    c = -np.dot(ops.flux, raw.u.reshape(-1)) / np.dot(ops.flux, u1)
    u_two = raw.u.reshape(-1) + c * u1
    one = MembraneSolver(S, None, 1.0, ops, v, dt).solve(v @ E.T, fb)
    assert np.abs(one.u.reshape(-1) - u_two).max() < 1e-10 * np.abs(u_two).max()
    # lagged: the factorisation of a perturbed shape preconditions the bordered GMRES
    v2 = v + 0.01 * np.sin(3.0 * v[:, [1, 2, 0]])
    S2, ops2, fb2 = single_layer_matrix(v2, f), membrane_operators(v2, f), bending_force_density(v2, f)
    direct = MembraneSolver(S2, None, 1.0, ops2, v2, dt).solve(v2 @ E.T, fb2)
    # two lagged routes: an LU that has not solved yet (S^T q computed at the new shape) and
    # one that has (``_solve_bordered_lagged``: the volume row from the products with S in
    # GMRES, S y of the solution from krylov's weights)
    unused = MembraneSolver(S, None, 1.0, ops, v, dt).factorization
    used_solver = MembraneSolver(S, None, 1.0, ops, v, dt)
    used_solver.solve(v @ E.T, fb)
    used = used_solver.factorization
    assert unused.border_row is None and used.border_row is not None
    for fac in (unused, used):
        lag = MembraneSolver(S2, None, 1.0, ops2, v2, dt, lagged=fac)
        sol = lag.solve(v2 @ E.T, fb2)
        assert lag.lagged and 0 < lag.lagged_iterations <= 12
        # GMRES stops at a relative residual LAGGED_RTOL (1e-6): the velocity is then 1-3e-7 off
        # (2e-8 with a double-precision preconditioner; the float32 one preconditions less well)
        assert np.abs(sol.u - direct.u).max() < 0.5 * LAGGED_RTOL * np.abs(direct.u).max()
        assert abs(np.dot(ops2.flux, sol.u.reshape(-1))) < 1e-9 * np.sum(np.abs(ops2.flux)) * np.abs(sol.u).max()
        np.testing.assert_allclose(sol.sigma, direct.sigma, atol=LAGGED_RTOL * np.abs(direct.sigma).max())


@pytest.mark.parametrize("lam", [0.1, 10.0])
def test_a_lagged_lu_preconditions_the_contrast_solve_to_the_same_solution(ellipsoid3, lam, monkeypatch):
    """For lam != 1 an earlier shape's LU stands in for P^-1 without inner iterations and the
    outer GMRES applies P itself: the solution must be the fresh solve's to gmres_rtol, with
    no factorisation; a lagged LU that cannot converge is replaced by a fresh one."""
    from bisolver.surface.helfrich import bending_force_density
    from bisolver.bie import viscosity_contrast
    dt = 1e-3
    v, f, S, K, ops = ellipsoid3
    v2 = v + 0.01 * np.sin(3.0 * v[:, [1, 2, 0]])
    S2, K2 = assemble_layers(v2, f, True)
    ops2, fb2 = membrane_operators(v2, f), bending_force_density(v2, f)
    fresh = membrane_solver(S2, K2, lam, ops2, v2, dt)
    direct = fresh.solve(v2 @ E.T, fb2)
    assert fresh.factorization.fresh_iterations > 0   # the outer GMRES iterates with a fresh LU too
    old = membrane_solver(S, K, lam, ops, v, dt)
    old.solve(v @ E.T, bending_force_density(v, f))
    lag = membrane_solver(S2, K2, lam, ops2, v2, dt, lagged=old.factorization)
    sol = lag.solve(v2 @ E.T, fb2)
    assert lag.lagged and lag.factorization is old.factorization
    assert lag.lagged_iterations >= fresh.factorization.fresh_iterations
    # both stop at a true relative residual 1e-9 (measured: 1e-9 apart in u, 1.5e-9 in sigma; 1e-5
    # in sigma if the solution were M applied to GMRES's y: the float32 factors are linear only to rounding)
    assert np.abs(sol.u - direct.u).max() < 1e-8 * np.abs(direct.u).max()
    np.testing.assert_allclose(sol.sigma, direct.sigma, atol=1e-8 * np.abs(direct.sigma).max())
    assert abs(np.dot(ops2.flux, sol.u.reshape(-1))) < 1e-9 * np.sum(np.abs(ops2.flux)) * np.abs(sol.u).max()
    # one outer iteration cannot reach 1e-9 with a lagged LU: it must refactorise, not fail
    monkeypatch.setattr(viscosity_contrast, "LAGGED_CONTRAST_MAXITER", 1)
    refactored = membrane_solver(S2, K2, lam, ops2, v2, dt, lagged=old.factorization)
    again = refactored.solve(v2 @ E.T, fb2)
    assert not refactored.lagged and refactored.factorization is not old.factorization
    assert np.abs(again.u - direct.u).max() < 1e-8 * np.abs(direct.u).max()


@pytest.mark.parametrize("lam,dt", [(0.1, 0.0), (0.1, 1e-3), (10.0, 1e-3)])
def test_the_bordered_contrast_solve_equals_raw_solve_plus_flux_response(ellipsoid3, lam, dt):
    """For lam != 1 the volume border is one more row of the outer GMRES; it must give the
    two-solve construction u = u_raw + c u_1 (u_1: the response to mu n, a second GMRES solve)
    to the GMRES tolerance, with zero flux to rounding, fresh and with a lagged LU."""
    from bisolver.surface.helfrich import bending_force_density
    v, f, S, K, ops = ellipsoid3
    fb = bending_force_density(v, f)
    v2 = v + 0.01 * np.sin(3.0 * v[:, [1, 2, 0]])
    S2, K2 = assemble_layers(v2, f, True)
    ops2, fb2 = membrane_operators(v2, f), bending_force_density(v2, f)
    raw_solver = membrane_solver(S2, K2, lam, ops2, v2, dt, volume_border=False)
    raw = raw_solver.solve(v2 @ E.T, fb2)
    u1, s1, _ = raw_solver._solve_raw(raw_solver.mu * ops2.normals.reshape(-1), np.zeros(len(v2)))
    c = -np.dot(ops2.flux, raw.u.reshape(-1)) / np.dot(ops2.flux, u1)
    u_two, s_two = raw.u.reshape(-1) + c * u1, raw.sigma + c * s1
    old = membrane_solver(S, K, lam, ops, v, dt)
    old.solve(v @ E.T, fb)
    for lagged in (None, old.factorization):
        solver = membrane_solver(S2, K2, lam, ops2, v2, dt, lagged=lagged)
        one = solver.solve(v2 @ E.T, fb2)
        assert solver.lagged == (lagged is not None)
        assert np.abs(one.u.reshape(-1) - u_two).max() < 1e-8 * np.abs(u_two).max()
        np.testing.assert_allclose(one.sigma, s_two, atol=1e-8 * np.abs(s_two).max())
        assert abs(np.dot(ops2.flux, one.u.reshape(-1))) < 1e-13 * np.sum(np.abs(ops2.flux)) * np.abs(one.u).max()
        assert np.abs(ops2.div @ one.u.reshape(-1)).max() < 1e-6 * np.abs(one.u).max()


def test_the_refactorisation_threshold_counts_iterations_beyond_the_fresh_solves():
    """A lagged LU is dropped when the last step's lagged solves took more than
    REFACTOR_ITERATIONS iterations beyond what the solves at its own shape took (0 for lam = 1)."""
    from bisolver.bie.factorization import Factorization, REFACTOR_ITERATIONS, reusable_factorization
    direct = Factorization(lu=(None, None), dt=1e-3, mu=1.0, N=1)
    iterated = Factorization(lu=(None, None), dt=1e-3, mu=5.5, N=1, fresh_iterations=16)
    assert reusable_factorization(direct, 3, 25, REFACTOR_ITERATIONS) is direct
    assert reusable_factorization(direct, 3, 25, REFACTOR_ITERATIONS + 1) is None
    assert reusable_factorization(iterated, 3, 25, REFACTOR_ITERATIONS + 16) is iterated
    assert reusable_factorization(iterated, 3, 25, REFACTOR_ITERATIONS + 17) is None
    assert reusable_factorization(iterated, 25, 25, 0) is None   # the periodic fresh LU
    assert reusable_factorization(iterated, 3, 1, 0) is None


def test_bad_parameters(sphere3):
    v, f, S, K, ops = sphere3
    with pytest.raises(ValueError, match="lam"):
        membrane_solver(S, K, -1.0, ops, v)
    with pytest.raises(ValueError, match="double layer"):
        membrane_solver(S, None, 2.0, ops, v)
    with pytest.raises(ValueError, match="lam = 1"):
        MembraneSolver(S, K, 2.0, ops, v)   # the lam = 1 solver refuses a contrast
    with pytest.raises(ValueError, match="dt_implicit"):
        MembraneSolver(S, None, 1.0, ops, v, dt_implicit=-1.0)


def test_first_guess_extrapolates_the_last_solves_and_forgets_superseded_attempts():
    from bisolver.bie.factorization import Factorization
    fac = Factorization(lu=(None, None), dt=1e-3, mu=1.0, N=1)
    assert fac.first_guess(0.1, 2) is None
    fac.remember(np.array([1.0, 2.0]), 0.1)
    assert np.array_equal(fac.first_guess(0.2, 2), [1.0, 2.0])        # one solve: reuse it
    fac.remember(np.array([2.0, 4.0]), 0.2)
    assert np.allclose(fac.first_guess(0.3, 2), [3.0, 6.0])           # linear in t
    fac.remember(np.array([9.0, 9.0]), 0.35)                          # an attempt that is rejected ...
    fac.remember(np.array([2.5, 5.0]), 0.25)                          # ... and retried shorter
    assert [t for t, _ in fac.history] == [0.1, 0.2, 0.25]
    assert np.allclose(fac.first_guess(0.3, 2), [3.0, 6.0])
    assert fac.first_guess(0.3, 3) is None                            # other size: no guess
    quad = Factorization(lu=(None, None), dt=1e-3, mu=1.0, N=1)
    for t in (1.0, 2.0, 3.5):
        quad.remember(np.array([t * t]), t)
    assert np.allclose(quad.first_guess(4.0, 1), [16.0])              # quadratic through three (linear: 15)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_dense_products_match_numpy(ellipsoid3, dtype):
    """The numba products used on S (double sums, vectorised) equal numpy's up to rounding."""
    from bisolver.bie.dense import dense_matvec, dense_matvec_rmatvec
    S = np.ascontiguousarray(ellipsoid3[2], dtype=dtype)
    x, q = np.random.default_rng(3).normal(size=(2, S.shape[0]))
    ref, ref_t = S.astype(np.float64) @ x, S.astype(np.float64).T @ q
    scale = np.abs(S).max() * np.abs(x).sum()
    assert np.abs(dense_matvec(S, x) - ref).max() < 1e-13 * scale
    y, y_t = dense_matvec_rmatvec(S, x, q)
    assert np.abs(y - ref).max() < 1e-13 * scale and np.abs(y_t - ref_t).max() < 1e-13 * scale
    y = dense_matvec(S[:7], x)   # a row count that is not a multiple of the 4-row blocks
    assert y.shape == (7,) and np.abs(y - ref[:7]).max() < 1e-13 * scale


def test_lagged_preconditioner_uses_single_precision_factors_and_direct_solves_double(ellipsoid3):
    """A fresh factorisation solves in double; its float32 copy preconditions lagged solves,
    whose GMRES still reaches LAGGED_RTOL against the direct solve at the same shape."""
    v, f, S, _, ops = ellipsoid3
    fresh = MembraneSolver(S, None, 1.0, ops, v, dt_implicit=1e-3)
    fac = fresh.factorization
    assert fac.lu_single[0].dtype == np.float32 and not fresh.lagged
    rhs = np.random.default_rng(5).normal(size=2 * len(v))
    exact = fresh._lu(rhs)
    approx = fac.precondition(rhs)
    assert 0 < np.abs(approx - exact).max() < 1e-3 * np.abs(exact).max()
    g = v @ E.T
    direct = fresh.solve(g, np.zeros_like(v))
    lagged = MembraneSolver(S, None, 1.0, ops, v, dt_implicit=1e-3, lagged=fac)
    assert lagged.lagged
    sol = lagged.solve(g, np.zeros_like(v))
    assert np.abs(sol.u - direct.u).max() < 10 * LAGGED_RTOL * np.abs(direct.u).max()
