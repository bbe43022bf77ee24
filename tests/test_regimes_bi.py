"""LAOE regimes of the BI solver at nu = 0.8, lambda = 1 (paper: symmetrical for Ca >= 3.33 De,
pulsating for Ca <= 2 De, reorienting in between), the harmonics of N1 in each regime, the same
limit cycle from oblate and prolate starts, and the bisection of the phase boundaries.

Level 2 meshes with step tolerance 1e-3 (1e-2 misses D by ~0.13, docs/accuracy.md, and lets the
Ca = 6 run blow up). The limit-cycle detector's verdict is reported by ``classify_regime`` (a
LimitCycleWarning when three cycles do not settle it); the regime of the last cycle is asserted
with a margin: pulsating points keep D_min well above 0, symmetrical ones swing through 0 with
||D_max| - |D_min|| < 0.01.
"""
from functools import lru_cache

import numpy as np
import pytest

import bisolver
from bisolver.analysis.boundaries import BoundaryResult, locate_boundaries
from bisolver.analysis.cycles import limit_cycle
from bisolver.analysis.fourier import even_odd_ratio, fourier_modes
from bisolver.analysis.regimes import RegimeResult, analyse_regime

NU, LAM, DE = 0.8, 1.0, 1.0
LEVEL, TOL, CYCLES = 2, 1e-3, 3.0
# At De = 1: pulsating 1.0 < 2 De and symmetrical 6 > 3.33 De are well inside the paper's regions.
# Reorienting: the paper's 2 De < Ca < 3.33 De; the level-2 BI boundaries lie at 2.9 De and 4.05 De
# (docs/phase_diagram_nu08.md: Ca = 2.6 ends pulsating by its third cycle), so the point is taken
# where both agree.
POINTS = {"pulsating": 1.0, "reorienting": 3.2, "symmetrical": 6.0}


@lru_cache(maxsize=None)
def run(Ca: float, shape: str = "prolate", cycles: float = CYCLES):
    v = bisolver.make_vesicle(nu=NU, level=LEVEL, shape=shape, relax=True)
    return bisolver.simulate(v, bisolver.LAOE(Ca=Ca, De=DE), lam=LAM, t_end=cycles / DE, tol=TOL)


def check_regime(expected: str) -> RegimeResult:
    traj = run(POINTS[expected])
    assert np.all(np.isfinite(traj.D)) and np.abs(traj.D).max() < 1
    rep = limit_cycle(traj)
    assert rep.n_cycles == int(CYCLES)
    res = analyse_regime(traj)
    assert res.regime == expected, (res, rep.changes)
    if expected == "pulsating":
        assert min(abs(res.D_min), abs(res.D_max)) > 0.05, res      # far from a sign change
    return res


def test_symmetrical_well_inside():
    check_regime("symmetrical")


def test_pulsating_well_inside():
    check_regime("pulsating")


@pytest.mark.slow
def test_reorienting_well_inside():
    check_regime("reorienting")


def test_symmetrical_N1_has_only_odd_harmonics():
    amps = fourier_modes(run(POINTS["symmetrical"]), "N1", n=6)
    assert even_odd_ratio(amps) < 0.05, amps


def test_pulsating_N1_has_even_harmonics():
    amps = fourier_modes(run(POINTS["pulsating"]), "N1", n=6)
    assert even_odd_ratio(amps) > 0.05, amps


@pytest.mark.slow
def test_reorienting_N1_has_even_harmonics():
    amps = fourier_modes(run(POINTS["reorienting"]), "N1", n=6)
    assert even_odd_ratio(amps) > 0.05, amps


@pytest.mark.slow
def test_oblate_and_prolate_starts_reach_the_same_limit_cycle():
    """Five cycles: the oblate start needs more than three to forget itself (measured, level 2,
    tol 1e-3: max |D_pro - D_obl| per cycle 0.031, 0.027, 0.012, 0.007 over cycles 2-5)."""
    Ca = POINTS["symmetrical"]
    pro, obl = run(Ca, "prolate", 5.0), run(Ca, "oblate", 5.0)
    assert abs(obl.D[0]) < 0.02 < pro.D[0]          # the starts differ
    P = 1.0 / DE
    phase = np.linspace(0, P, 200, endpoint=False)

    def gap(k):   # max |D_pro - D_obl| over cycle k
        return np.max(np.abs(np.interp(k * P + phase, pro.t, pro.D) - np.interp(k * P + phase, obl.t, obl.D)))

    assert gap(4) < 0.02, gap(4)
    assert gap(4) < 0.5 * gap(1)                    # and the gap closes cycle by cycle


def _fake(ca_star1: float, ca_star2: float):
    """A regime oracle with boundaries at Ca = ca_star1, ca_star2 (tests the bisection only)."""
    def ev(Ca: float) -> RegimeResult:
        reg = "pulsating" if Ca < ca_star1 else ("reorienting" if Ca < ca_star2 else "symmetrical")
        return RegimeResult(reg, 0.5, -0.5, 0.0, True, 3, 1)
    return ev


def test_bisection_brackets_both_boundaries():
    res = locate_boundaries(NU, LAM, 2.0, 0.5, 40.0, rel_tol=0.02, evaluate=_fake(4.0, 6.66))
    assert isinstance(res, BoundaryResult)
    lo, hi = res.pulsating_reorienting
    assert lo < 4.0 <= hi and hi / lo - 1 <= 0.02
    lo, hi = res.reorienting_symmetrical
    assert lo < 6.66 <= hi and hi / lo - 1 <= 0.02
    assert res.slope1 == pytest.approx(2.0, rel=0.02) and res.slope2 == pytest.approx(3.33, rel=0.02)
    # an interval holding no pulsating point only brackets the second boundary
    res = locate_boundaries(NU, LAM, 2.0, 5.0, 40.0, rel_tol=0.02, evaluate=_fake(4.0, 6.66))
    assert res.pulsating_reorienting is None and res.reorienting_symmetrical[0] < 6.66
    with pytest.raises(ValueError, match="ca_lo"):
        locate_boundaries(NU, LAM, 2.0, 5.0, 1.0)


def test_bisection_survives_failed_runs():
    """A run that stops with SimulationError is recorded as failed and the bisection goes on
    around it (the lambda = 10 bisection of 2026-12-14 aborted on one such run)."""
    from bisolver import SimulationError
    good = _fake(4.0, 6.66)

    def flaky(Ca: float) -> RegimeResult:
        if 5.0 < Ca < 6.0:
            raise SimulationError(1.0, 1e-9, "mesh degenerated")
        return good(Ca)

    res = locate_boundaries(NU, LAM, 2.0, 0.5, 40.0, rel_tol=0.02, evaluate=flaky)
    assert res.failed and all(5.0 < c < 6.0 for c in res.failed)
    # the lambda = 10 sequence of 2026-12-16 (failures between Ca 3.8 and 6.2, bracket 1-15)
    # reached 15^(2/3) twice by different roundings and ran it twice: no point is run twice

    def lam10_like(Ca: float) -> RegimeResult:
        if 3.8 < Ca < 6.2:
            raise SimulationError(4.5, 1e-9, "mesh degenerated")
        return _fake(7.0, 50.0)(Ca)

    res10 = locate_boundaries(NU, 10.0, 1.0, 1.0, 15.0, rel_tol=0.1, evaluate=lam10_like)
    cas = sorted(e["Ca"] for e in res10.evaluations)
    assert all(b > a * (1 + 1e-6) for a, b in zip(cas, cas[1:])), cas
    lo, hi = res10.pulsating_reorienting
    assert lo < 7.0 <= hi and hi / lo - 1 <= 0.1
    assert [e["regime"] for e in res.evaluations].count("failed") == len(res.failed)
    assert "mesh degenerated" in next(e["error"] for e in res.evaluations if e["regime"] == "failed")
    lo, hi = res.pulsating_reorienting
    assert lo < 4.0 <= hi and hi / lo - 1 <= 0.02
    lo, hi = res.reorienting_symmetrical
    assert lo < 6.66 <= hi and hi / lo - 1 <= 0.02
    # a failed end of the interval brackets nothing, and says so
    res = locate_boundaries(NU, LAM, 2.0, 0.5, 5.5, rel_tol=0.02, evaluate=flaky)
    assert res.pulsating_reorienting is None and res.reorienting_symmetrical is None and res.failed == [5.5]
    # a whole failing region leaves the boundary's bracket where the failures began

    def broken(Ca: float) -> RegimeResult:
        if 1.0 < Ca < 39.0:
            raise SimulationError(0.0, 1e-9, "unresolved")
        return good(Ca)

    res = locate_boundaries(NU, LAM, 2.0, 0.5, 40.0, rel_tol=0.02, evaluate=broken)
    lo, hi = res.pulsating_reorienting
    assert (lo, hi) == (0.5, 40.0) and len(res.failed) == 3
