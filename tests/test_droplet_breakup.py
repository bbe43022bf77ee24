"""Breakup of a clean drop in steady planar extension (bisolver.analysis.breakup; docs/droplets.md,
"Breakup in steady planar extension")."""
import numpy as np
import pytest

from bisolver.analysis import breakup
from bisolver.analysis.breakup import BreakupCriteria, BreakupRun, bisect_critical_ca, classify_run, relaxation_time


def taylor_D(Ca, lam):
    return 2 * Ca * (19 * lam + 16) / (16 * lam + 16)


def test_subcritical_drop_is_steady_and_supercritical_drop_grows():
    """Level 3, lam = 1 (Ca_c between 0.0933 and 0.0946 there): Ca = 0.06 settles to a D above
    Taylor's first-order value by less than 25 %; Ca = 0.15 passes L/B = 3 within 6 tau, D rising
    by more than 0.01 in every half relaxation time."""
    low = classify_run(0.06, 1.0, 3)
    assert low.outcome == "steady", low.reason
    assert abs(low.drift) < 5e-4 and low.t_end <= 31 * relaxation_time(1.0)
    assert taylor_D(0.06, 1.0) < low.D_end < 1.25 * taylor_D(0.06, 1.0)
    high = classify_run(0.15, 1.0, 3)
    assert high.outcome == "breaking" and high.reason.startswith("L/B 3"), high.reason
    assert high.D_end >= 0.5 and high.t_end < 6 * relaxation_time(1.0)
    every_half_tau = np.arange(0.0, high.t_end, 0.5 * relaxation_time(1.0))
    assert np.all(np.diff(np.interp(every_half_tau, high.t, high.D)) > 0.01)   # grows without a plateau
    assert np.interp(0.5 * high.t_end, high.t, high.D) < 0.4


def test_bisection_halves_the_bracket_and_refuses_a_bad_one(monkeypatch):
    """The bisection logic on a stand-in classifier with Ca_c = 0.1234."""
    calls = []

    def fake(Ca, lam, level, criteria=None, settings=None, drop=None):
        calls.append(Ca)
        out = "steady" if Ca < 0.1234 else "breaking"
        return BreakupRun(Ca, lam, level, out, "", 1.0, 0.2, 0.2, 0.0, 1, 0.0)

    monkeypatch.setattr(breakup, "classify_run", fake)
    lo, hi, runs = bisect_critical_ca(1.0, 0.08, 0.25, 0.002)
    assert lo < 0.1234 <= hi and hi - lo <= 0.002 and len(runs) == len(calls) == 2 + 7
    with pytest.raises(ValueError, match="not steady"):
        bisect_critical_ca(1.0, 0.2, 0.25, 0.002)


def test_criteria_reject_a_run_that_is_still_drifting():
    """A drop at Ca = 0.08 (level 2) is not yet steady at 5 tau: with t_max = t_min = 5 tau
    it ends undecided."""
    r = classify_run(0.08, 1.0, 2, BreakupCriteria(t_min_tau=5.0, t_max_tau=5.0, window_tau=2.0))
    assert r.outcome == "undecided" and abs(r.drift) > 5e-4


@pytest.mark.slow
def test_bisection_brackets_ca_c_at_level_3():
    """lam = 1, level 3: bisection from [0.08, 0.25] to a width below 0.0025 gives the bracket of
    docs/droplets.md (0.0933 steady, 0.0946 breaking); the steady end stays steady to 100 tau."""
    lo, hi, runs = bisect_critical_ca(1.0, 0.08, 0.25, 0.0025, level=3)
    assert hi - lo < 0.0025
    assert 0.090 <= lo and hi <= 0.098
    confirm = classify_run(lo, 1.0, 3, BreakupCriteria(t_min_tau=100.0))
    assert confirm.outcome == "steady", confirm.reason


@pytest.mark.slow
def test_remeshed_drop_brackets_ca_c_near_0_1225():
    """lam = 1, level-3 start remeshed at 0.10 x the radius of curvature (docs/droplets.md,
    "Remeshed drops"): steady at Ca = 0.120, breaking at 0.125 (about 14 CPU min)."""
    from bisolver.dynamics.droplet_run import DropletSettings
    from bisolver.surface.remesh import RemeshSettings
    st = DropletSettings(remesh=RemeshSettings(curvature_fraction=0.10))
    assert classify_run(0.120, 1.0, 3, settings=st).outcome == "steady"
    assert classify_run(0.125, 1.0, 3, settings=st).outcome == "breaking"


@pytest.mark.slow
def test_remeshed_drop_at_lambda_0_1_breaks_between_0_16_and_0_20_whatever_the_threshold():
    """lam = 0.1, level-3 start remeshed at 0.15 x the radius of curvature, breaking at L/B 4
    (docs/droplets.md, "lambda = 0.1, remeshed"; about 6 CPU min): steady at Ca = 0.16 below
    L/B 3, breaking at 0.20, where L/B 3 comes first; the saddle-node Ca_c of 0.175 lies between."""
    from bisolver.dynamics.droplet_run import DropletSettings
    from bisolver.surface.remesh import RemeshSettings
    st = DropletSettings(remesh=RemeshSettings(curvature_fraction=0.15))
    crit = BreakupCriteria(lb_break=4.0)
    low = classify_run(0.16, 0.1, 3, crit, st)
    assert low.outcome == "steady" and low.lb_end < 3.0, low.reason
    high = classify_run(0.20, 0.1, 3, crit, st)
    assert high.outcome == "breaking" and high.D_end >= 0.6, high.reason
    assert 0 < high.time_to(3.0) < high.time_to(4.0) < 20.0


def test_saddle_node_fit_recovers_a_known_passage_law_and_the_apparent_critical_ca():
    from bisolver.analysis.breakup import saddle_node_fit
    ca = np.array([0.125, 0.13, 0.14, 0.16])
    t = 2.0 * (ca - 0.1225) ** -0.5 - 5.0
    fit = saddle_node_fit(ca, t)
    assert fit.Ca_c == pytest.approx(0.1225, abs=1e-7)
    assert fit.A == pytest.approx(2.0, rel=1e-5) and fit.t0 == pytest.approx(-5.0, abs=1e-4)
    # a drop that needs longer than the window is counted as steady: the window's Ca_c is higher
    assert fit.apparent_critical_ca(25.0) == pytest.approx(0.1225 + (2.0 / 30.0) ** 2, abs=1e-7)
    assert fit.apparent_critical_ca(25.0) > fit.apparent_critical_ca(100.0) > fit.Ca_c
    with pytest.raises(ValueError, match="window_tau"):
        fit.apparent_critical_ca(-6.0)
    with pytest.raises(ValueError, match="three"):
        saddle_node_fit(ca[:2], t[:2])


def test_time_to_an_aspect_ratio_interpolates_the_first_crossing():
    tau = relaxation_time(0.1)
    t = np.array([0.0, 1.0, 2.0, 3.0, 4.0]) * tau
    D = np.array([0.0, 0.3, 0.45, 0.55, 0.70])        # L/B 3 is D = 0.5, L/B 5 is D = 2/3
    r = BreakupRun(0.2, 0.1, 3, "breaking", "", t[-1], D[-1], D.max(), float("nan"), 4, 0.0, t, D)
    assert r.time_to(3.0) == pytest.approx(2.5)
    assert r.time_to(5.0) == pytest.approx(3.0 + (2 / 3 - 0.55) / 0.15)
    assert np.isnan(r.time_to(6.0))
    assert r.time_to(1.0) == 0.0
