"""Regimes, limit cycles, Fourier rheology and the quasi-spherical theory (issue 4 analysis)."""
from types import SimpleNamespace

import numpy as np
import pytest

import bisolver
from bisolver.analysis.cycles import LimitCycleWarning, limit_cycle
from bisolver.analysis.fourier import even_odd_ratio, harmonic_amplitudes
from bisolver.analysis.quasispherical import (E2, QuasiSphericalVesicle, exact_phase_boundaries, max_extension,
                                              paper_D, phase_boundaries, simulate_quasispherical)
from bisolver.analysis.regimes import LimitCycleNotReached, analyse_regime


def series(fn, De=2.0, cycles=6, n=1200):
    t = np.linspace(0, cycles / De, n * cycles + 1)
    return SimpleNamespace(t=t, D=fn(t), attrs={"De": De})


@pytest.mark.parametrize("fn, expected", [
    (lambda t: 0.3 * np.sin(2 * np.pi * 2 * t), "symmetrical"),
    (lambda t: 0.3 * np.sin(2 * np.pi * 2 * t) + 0.03, "reorienting"),
    (lambda t: 0.1 * np.sin(2 * np.pi * 2 * t) + 0.2, "pulsating"),
])
def test_paper_rule_on_periodic_signals(fn, expected):
    s = series(fn)
    assert bisolver.classify_regime(s) == expected
    r = analyse_regime(s)
    assert r.converged and r.cycles == 6


def test_threshold_is_the_papers_0_01():
    s = series(lambda t: 0.3 * np.sin(2 * np.pi * 2 * t) + 0.004)   # ||Dmax|-|Dmin|| = 0.008
    assert bisolver.classify_regime(s) == "symmetrical"
    s = series(lambda t: 0.3 * np.sin(2 * np.pi * 2 * t) + 0.006)   # 0.012
    assert bisolver.classify_regime(s) == "reorienting"


def test_transient_run_is_flagged_too_short():
    # decaying offset: cycle-to-cycle change stays above tolerance
    s = series(lambda t: 0.3 * np.sin(2 * np.pi * 2 * t) + 0.3 * np.exp(-t), cycles=3)
    rep = limit_cycle(s)
    assert not rep.converged
    with pytest.warns(LimitCycleWarning, match="limit cycle not reached"):
        bisolver.classify_regime(s)
    with pytest.raises(LimitCycleNotReached):
        bisolver.classify_regime(s, strict=True)
    with pytest.raises(LimitCycleNotReached, match="shorter than one flow period"):
        bisolver.classify_regime(SimpleNamespace(t=np.linspace(0, 0.2, 50), D=np.zeros(50), attrs={"De": 2.0}))


def test_limit_cycle_found_after_transient():
    s = series(lambda t: 0.3 * np.sin(2 * np.pi * 2 * t) + 0.3 * np.exp(-6 * t), cycles=8)
    rep = limit_cycle(s, tol=5e-3)
    assert rep.converged and 1 <= rep.first_settled <= 7


def test_fourier_amplitudes_of_known_harmonics():
    P = 0.5
    t = np.linspace(0, 4 * P, 4001)
    y = np.sin(2 * np.pi * t / P) + 0.1 * np.cos(4 * np.pi * t / P) + 0.2 * np.sin(6 * np.pi * t / P)
    a = harmonic_amplitudes(t, y, P, n=5, n_cycles=3)
    np.testing.assert_allclose(a, [1.0, 0.1, 0.2, 0.0, 0.0], atol=2e-4)
    assert even_odd_ratio(a) == pytest.approx(0.1, abs=1e-3)
    s = SimpleNamespace(t=t, N1=y, D=y, attrs={"De": 1 / P})
    np.testing.assert_allclose(bisolver.fourier_modes(s, "N1", n=3), [1.0, 0.1, 0.2], atol=2e-4)
    with pytest.raises(ValueError, match="name"):
        bisolver.fourier_modes(s, "N7")


# --- quasi-spherical theory -------------------------------------------------------------

def test_max_extension_and_boundaries():
    assert max_extension(0.8) == pytest.approx(np.sqrt(15 / 8) * np.sqrt(0.8 ** (-2 / 3) - 1))
    b1, b2 = phase_boundaries(0.5, lam=1.0)
    assert b2 == pytest.approx(2 * b1)
    assert b1 == pytest.approx(np.pi * 55 / 120 * np.log(3.0))
    # higher viscosity ratio shifts the boundaries to higher Ca (paper, lambda = 10)
    assert phase_boundaries(0.5, lam=10.0)[0] > b1
    with pytest.raises(ValueError, match="nu"):
        max_extension(1.2)


@pytest.mark.parametrize("lam, A0", [(1.0, 0.3), (10.0, -0.2), (0.1, 0.0)])
def test_mode_dynamics_reproduce_the_papers_closed_form(lam, A0):
    """In LAOE, Q = |Q|(cos th E2 + sin th E0) gives exactly the paper's D(t) = (L-1) cos th."""
    nu, Ca, De = 0.9, 12.0, 3.0
    L1 = max_extension(nu)
    E0 = np.diag([-1.0, -1.0, 2.0]) / np.sqrt(6)
    v = QuasiSphericalVesicle(nu=nu, lam=lam, Q=A0 * E2 + np.sqrt(1 - A0 ** 2) * E0)
    grad = lambda t: Ca * np.diag([-np.sin(2 * np.pi * De * t), np.sin(2 * np.pi * De * t), 0.0])
    ts = np.linspace(0, 2 / De, 41)
    got = []
    for i, t in enumerate(ts):
        if i:
            v.advance(grad, ts[i - 1], t)
        got.append((v.Q[0, 0] - v.Q[1, 1]) / 2)   # linearised D, as in the derivation
    np.testing.assert_allclose(got, paper_D(ts, Ca, De, nu, lam, A0=A0), atol=2e-6 * L1 + 1e-7)
    assert np.linalg.norm(v.Q) == pytest.approx(np.sqrt(2) * L1)


@pytest.mark.parametrize("nu, A0", [(0.9, 0.5), (0.95, 0.8)])
def test_theory_regimes_follow_its_phase_boundaries(nu, A0):
    """Classify QS runs on either side of the theory's own boundaries, and compare with the
    paper's small-A0 Eqs. CaDe1/CaDe2 (D0 = A0 (L_inf - 1))."""
    lam, De = 1.0, 2.0
    b1, b2 = exact_phase_boundaries(nu, A0, lam)

    def run(ratio):
        t, D = simulate_quasispherical(nu, Ca=ratio * De, De=De, lam=lam, cycles=2, A0=A0, linearised=True)
        return analyse_regime(SimpleNamespace(t=t, D=D, attrs={"De": De}))

    assert run(0.8 * b1).regime == "pulsating"
    assert abs(run(b1).D_min) < 1e-4                       # on CaDe1 the vesicle just reaches D = 0
    mid = run(np.sqrt(b1 * b2))
    assert mid.regime == "reorienting" and -mid.D_min < mid.D_max
    on = run(b2)                                           # on CaDe2 it just reaches the mirror shape
    assert on.regime == "symmetrical" and on.asymmetry < 1e-4
    # (above CaDe2 the theory over-reorients, |D_min| > D_max: it keeps its start, see below)
    # the paper's approximation ln((1+D0)/(1-D0)) for (L-1) ln((1+A0)/(1-A0)) is close for small D0
    p1, p2 = phase_boundaries(A0 * max_extension(nu), lam)
    rel = abs(p2 / b2 - 1)
    assert rel < 0.12 if A0 <= 0.5 else rel > 0.2   # and fails for a start far from A0 << 1


def test_theory_orbits_are_periodic_and_keep_their_start():
    """Where the theory fails: at leading order every orbit is closed, so the oblate and the
    prolate start give different cycles (the paper's BI runs forget the start)."""
    kw = dict(nu=0.85, Ca=20.0, De=3.0, lam=1.0, cycles=4)
    t, Dp = simulate_quasispherical(shape="prolate", **kw)
    _, Do = simulate_quasispherical(shape="oblate", **kw)
    s = SimpleNamespace(t=t, D=Dp, attrs={"De": 3.0})
    assert limit_cycle(s, tol=1e-5).first_settled == 1          # periodic from the first cycle
    assert abs(Do[0]) < 1e-12 and Dp[0] > 0.1
    assert np.max(np.abs(Dp - Do)) > 0.1                        # and the start is never forgotten
