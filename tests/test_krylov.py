"""Right-preconditioned GMRES (bisolver.bie.krylov) against direct solves."""
import numpy as np
import pytest

from bisolver.bie.krylov import gmres


def _system(n=80, seed=0, spread=0.3):
    """A = I + spread * (random, scaled): eigenvalues clustered around 1, well conditioned."""
    rng = np.random.default_rng(seed)
    A = np.eye(n) + spread * rng.standard_normal((n, n)) / np.sqrt(n)
    return A, rng.standard_normal(n)


def test_reaches_the_true_relative_residual():
    A, b = _system()
    for rtol in (1e-4, 1e-8, 1e-11):
        res = gmres(lambda x: A @ x, b, lambda y: y, rtol=rtol, maxiter=80)
        assert res.converged
        assert np.linalg.norm(b - A @ res.x) <= 1.01 * rtol * np.linalg.norm(b)
    # and the iterations grow as the tolerance tightens (the stopping test is not trivial)
    its = [gmres(lambda x: A @ x, b, lambda y: y, rtol=t, maxiter=80).iterations for t in (1e-2, 1e-10)]
    assert its[0] < its[1]


def test_exact_preconditioner_needs_one_iteration():
    A, b = _system(spread=3.0)   # far from the identity: unpreconditioned GMRES needs many
    Ainv = np.linalg.inv(A)
    res = gmres(lambda x: A @ x, b, lambda y: Ainv @ y, rtol=1e-10, maxiter=5)
    assert res.converged and res.iterations == 1
    np.testing.assert_allclose(res.x, np.linalg.solve(A, b), rtol=1e-9, atol=1e-12)
    assert gmres(lambda x: A @ x, b, lambda y: y, rtol=1e-10, maxiter=5).converged is False


def test_preconditioner_applied_from_the_right():
    """With M = a perturbed inverse, the solution still solves A x = b (not M A x = M b)."""
    A, b = _system(spread=3.0, seed=1)
    rng = np.random.default_rng(2)
    Mi = np.linalg.inv(A + 0.05 * rng.standard_normal(A.shape))
    res = gmres(lambda x: A @ x, b, lambda y: Mi @ y, rtol=1e-10, maxiter=40)
    assert res.converged and 1 < res.iterations < 40
    np.testing.assert_allclose(A @ res.x, b, atol=1e-9 * np.linalg.norm(b))


def test_first_guess():
    A, b = _system(seed=3)
    x = np.linalg.solve(A, b)
    assert gmres(lambda v: A @ v, b, lambda y: y, x0=x, rtol=1e-8).iterations == 0
    cold = gmres(lambda v: A @ v, b, lambda y: y, rtol=1e-8, maxiter=80)
    warm = gmres(lambda v: A @ v, b, lambda y: y, x0=x + 1e-4 * np.abs(x).max(), rtol=1e-8, maxiter=80)
    assert warm.converged and warm.iterations < cold.iterations
    assert np.linalg.norm(b - A @ warm.x) <= 1.01e-8 * np.linalg.norm(b)


def test_not_converged_returns_best_iterate():
    A, b = _system(n=60, spread=3.0, seed=4)
    res = gmres(lambda x: A @ x, b, lambda y: y, rtol=1e-12, maxiter=5)
    assert not res.converged and res.iterations == 5
    # the iterate minimises the residual over the space: better than x = 0
    assert np.linalg.norm(b - A @ res.x) < np.linalg.norm(b)


def test_exact_solution_in_the_space_and_zero_rhs():
    A = np.diag([1.0, 2.0, 3.0, 4.0])
    b = np.array([1.0, 1.0, 0.0, 0.0])   # Krylov space of dimension 2 holds the solution
    res = gmres(lambda x: A @ x, b, lambda y: y, rtol=1e-14, maxiter=4)
    assert res.converged and res.iterations == 2
    np.testing.assert_allclose(res.x, [1.0, 0.5, 0.0, 0.0], atol=1e-14)
    z = gmres(lambda x: A @ x, np.zeros(4), lambda y: y)
    assert z.converged and z.iterations == 0 and not z.x.any()


def test_bad_parameters():
    A, b = _system(n=5)
    with pytest.raises(ValueError, match="rtol"):
        gmres(lambda x: A @ x, b, lambda y: y, rtol=0.0)
    with pytest.raises(ValueError, match="maxiter"):
        gmres(lambda x: A @ x, b, lambda y: y, maxiter=0)


def test_weights_combine_the_matvec_arguments_into_the_solution():
    """x = sum_j weights[j] a_j over the vectors matvec saw, so a side product B a_j
    recorded by matvec gives B x (with and without a first guess, converged or not)."""
    A, b = _system(seed=5)
    B = np.random.default_rng(6).standard_normal((7, A.shape[0]))
    for x0, maxiter in ((None, 80), (0.1 * np.ones(A.shape[0]), 80), (None, 3)):
        seen = []

        def mv(a):
            seen.append(B @ a)
            return A @ a
        res = gmres(mv, b, lambda y: y, x0=x0, rtol=1e-10, maxiter=maxiter)
        assert len(res.weights) == len(seen)
        np.testing.assert_allclose(res.weights @ np.array(seen), B @ res.x, rtol=1e-9, atol=1e-12)
    assert not res.converged
