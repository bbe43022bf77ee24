"""Triangle rules: polynomial exactness, and spectral convergence of the Duffy rule on the
1/r singularity (exact value sqrt(2) asinh(1) on the unit right triangle, vertex at origin)."""
import numpy as np
import pytest

from bisolver.bie.quadrature import duffy_rule, integrate, subdivided_rule, triangle_rule

TRI = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _monomial_exact(p, q):
    # int_T x^p y^q over the unit right triangle = p! q! / (p + q + 2)!
    from math import factorial
    return factorial(p) * factorial(q) / factorial(p + q + 2)


@pytest.mark.parametrize("degree", [1, 2, 5])
def test_rules_exact_to_degree(degree):
    rule = triangle_rule(degree)
    assert np.isclose(rule[1].sum(), 1.0)
    for p in range(degree + 1):
        for q in range(degree + 1 - p):
            val = integrate(lambda x: x[:, 0] ** p * x[:, 1] ** q, TRI, rule)
            assert np.isclose(val, _monomial_exact(p, q), rtol=1e-12, atol=1e-14)
    # and not exact one degree higher (the rule is what it claims, no more)
    p = degree + 1
    assert not np.isclose(integrate(lambda x: x[:, 0] ** p, TRI, rule), _monomial_exact(p, 0), rtol=1e-10)


def test_subdivided_rule_converges_like_h6():
    f = lambda x: np.exp(x[:, 0] + 2 * x[:, 1])  # noqa: E731
    ref = integrate(f, TRI, subdivided_rule(4))
    e1 = abs(integrate(f, TRI, subdivided_rule(0)) - ref)
    e2 = abs(integrate(f, TRI, subdivided_rule(1)) - ref)
    assert np.log2(e1 / e2) > 5.0


def test_duffy_rule_singular_vertex_converges_spectrally():
    exact = np.sqrt(2.0) * np.arcsinh(1.0)
    g = lambda x: 1.0 / np.linalg.norm(x, axis=1)  # noqa: E731
    errs = [abs(integrate(g, TRI, duffy_rule(n)) - exact) for n in (2, 4, 8, 12)]
    assert errs[2] < 1e-6 and errs[3] < 1e-8
    assert errs[3] < errs[2] < errs[1] < errs[0]
    assert np.isclose(duffy_rule(5)[1].sum(), 1.0)
    # the regular rule, in contrast, is poor on the singular integrand
    assert abs(integrate(g, TRI, subdivided_rule(2)) - exact) > 10 * errs[2]


def test_bad_arguments():
    with pytest.raises(ValueError, match="degree"):
        triangle_rule(7)
    with pytest.raises(ValueError, match="levels"):
        subdivided_rule(-1)
    with pytest.raises(ValueError, match="n must"):
        duffy_rule(0)
