"""Limit-cycle acceleration: one-mode extrapolation of the stroboscopic map (analysis.settle)."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bisolver.analysis.settle import cycle_extremes, extrapolate_fixed_point, settle

OMEGA = 2.0 * np.pi
A_SLOW, B_FAST = 0.05, 3.0       # relaxation rates: multipliers exp(-0.25) and exp(-15) per 5 periods


def _rhs(t, z):
    """Two linearly forced relaxations, x' = -a (x - sin wt), y' = -b (y - cos wt)."""
    x, y = z
    return [-A_SLOW * (x - np.sin(OMEGA * t)), -B_FAST * (y - np.cos(OMEGA * t))]


def _fixed_point() -> np.ndarray:
    """The limit cycle at t = whole periods: x = -a w / (a^2 + w^2), y = b^2 / (b^2 + w^2)."""
    return np.array([-A_SLOW * OMEGA / (A_SLOW ** 2 + OMEGA ** 2), B_FAST ** 2 / (B_FAST ** 2 + OMEGA ** 2)])


def _run_block(z, cycles=5):
    sol = solve_ivp(_rhs, (0.0, float(cycles)), z, rtol=1e-11, atol=1e-13, dense_output=True)
    t = np.linspace(0.0, cycles, 200 * cycles + 1)
    zz = sol.sol(t)
    return sol.y[:, -1], t, zz[0] + zz[1], None


def test_extrapolation_of_a_linear_map_removes_the_slow_mode():
    rng = np.random.default_rng(1)
    n = 40
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    mult = np.concatenate([[0.9], rng.uniform(-0.05, 0.05, n - 1)])   # one slow mode, the rest fast
    A = Q @ np.diag(mult) @ Q.T
    x_star = rng.normal(size=n)
    xs = [x_star + rng.normal(size=n)]
    for _ in range(8):      # the fast modes decay first (0.05^6 ~ 1e-8)
        xs.append(x_star + A @ (xs[-1] - x_star))
    ex = extrapolate_fixed_point(*xs[-3:])
    assert ex.applied
    assert ex.rho == pytest.approx(0.9, abs=1e-5)
    assert ex.alignment > 0.999
    before = np.linalg.norm(xs[-1] - x_star)
    after = np.linalg.norm(ex.state - x_star)
    assert after < 1e-4 * before


def test_extrapolation_refuses_what_one_mode_does_not_describe():
    x0 = np.zeros(3)
    # a growing mode (rho > 1): no fixed point to extrapolate to
    grow = extrapolate_fixed_point(x0, x0 + [1.0, 0, 0], x0 + [2.1, 0, 0])
    assert not grow.applied and grow.rho == pytest.approx(1.1) and np.array_equal(grow.state, [2.1, 0, 0])
    # two modes of equal size: successive differences not parallel
    turn = extrapolate_fixed_point(x0, x0 + [1.0, 0, 0], x0 + [1.0, 0.5, 0])
    assert not turn.applied and turn.alignment == pytest.approx(0.0)
    # an oscillating mode (rho < 0)
    flip = extrapolate_fixed_point(x0, x0 + [1.0, 0, 0], x0 + [0.5, 0, 0])
    assert not flip.applied and flip.rho == pytest.approx(-0.5)
    still = extrapolate_fixed_point(x0, x0, x0)
    assert not still.applied
    with pytest.raises(ValueError, match="max_rho"):
        extrapolate_fixed_point(x0, x0, x0, max_rho=1.0)
    with pytest.raises(ValueError, match="one shape"):
        extrapolate_fixed_point(x0, x0, np.zeros(4))


def test_settle_reaches_the_limit_cycle_of_a_slow_forced_system():
    z0 = np.array([1.0, 0.0])   # the fast mode spoils the first pair of block differences
    rep = settle(z0, _run_block, period=1.0, block_cycles=5, max_blocks=8, drift_tol=1e-5)
    assert rep.settled
    assert any(b["extrapolated"] for b in rep.blocks)
    assert np.abs(rep.state - _fixed_point()).max() < 1e-5
    # plain stepping over the same number of periods is still far off (slow mode e^(-0.05 t))
    plain = z0
    for _ in range(len(rep.blocks)):
        plain = _run_block(plain)[0]
    assert np.abs(plain - _fixed_point()).max() > 1e-2
    assert rep.cycles == 5 * len(rep.blocks) <= 25


def test_settle_without_extrapolation_when_it_is_refused():
    z0 = np.array([1.0, _fixed_point()[1]])   # on the slow manifold: the first differences align
    rep = settle(z0, _run_block, period=1.0, block_cycles=5, max_blocks=3, drift_tol=1e-9,
                 accept=lambda old, new: False)
    assert not rep.settled and rep.cycles == 15
    assert not any(b["extrapolated"] for b in rep.blocks)
    assert rep.blocks[1]["reason"] == "extrapolated state rejected"
    assert rep.blocks[1]["rho"] == pytest.approx(np.exp(-5 * A_SLOW), rel=1e-6)


def test_cycle_extremes_and_validation():
    t = np.linspace(0.0, 3.0, 3001)
    ext = cycle_extremes(t, 0.5 * np.sin(OMEGA * t) + 0.1 * np.arange(len(t)) / len(t), 1.0)
    assert ext.shape == (3, 2)
    assert ext[0, 0] == pytest.approx(0.5 + 0.1 * 0.25 / 3, abs=2e-3)
    with pytest.raises(ValueError, match="block_cycles"):
        settle(np.zeros(2), _run_block, 1.0, block_cycles=0)
    with pytest.raises(ValueError, match="max_blocks"):
        settle(np.zeros(2), _run_block, 1.0, block_cycles=3, max_blocks=1)
    with pytest.raises(ValueError, match="drift_tol"):
        settle(np.zeros(2), _run_block, 1.0, block_cycles=3, drift_tol=0)


def test_settle_limit_cycle_keeps_area_and_volume_and_reaches_the_target_shape(monkeypatch):
    """The vesicle wrapper with ``simulate`` replaced by a contracting map towards a rotated
    copy of the shape (a rigid rotation: same area and volume), D offset by the distance."""
    import bisolver
    from bisolver.surface.geometry import enclosed_volume, total_area

    ves = bisolver.make_vesicle(nu=0.8, level=2, relax=False)
    x_start = ves.vertices

    def rot(a):
        c, s = np.cos(a), np.sin(a)
        return x_start @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T

    target = rot(0.05)
    flow = bisolver.LAOE(Ca=3.0, De=2.0)
    calls = []

    class FakeTrajectory:
        def __init__(self, x_end, t, D):
            self.final_vertices, self.t, self.D = x_end, t, D

    def fake_simulate(vesicle, flow_, lam=1.0, t_end=1.0, tol=None, settings=None):
        calls.append(t_end)
        x = vesicle.vertices
        t = np.linspace(0.0, t_end, 2001)
        dist = np.linalg.norm(x - target)
        decay = 0.8 ** (t / t_end)              # rho = 0.8 per block, D offset follows the state
        D = 0.4 * np.sin(2 * np.pi * flow_.De * t) + 0.05 * dist * decay
        return FakeTrajectory(target + 0.8 * (x - target), t, D)

    monkeypatch.setattr(bisolver, "simulate", fake_simulate)
    from bisolver.analysis.settle import settle_limit_cycle

    seen = []
    rep = settle_limit_cycle(bisolver.Vesicle(rot(0.3), ves.faces), flow, block_cycles=4, max_blocks=6, drift_tol=1e-4,
                             on_block=lambda k, traj: seen.append((k, traj.final_vertices)))
    assert calls and all(c == pytest.approx(4 / flow.De) for c in calls)
    assert [k for k, _ in seen] == list(range(len(rep.blocks))) == list(range(len(calls)))
    assert np.array_equal(seen[-1][1], rep.state)     # the hook sees each block's final shape
    assert any(b["extrapolated"] for b in rep.blocks) and rep.settled
    assert rep.blocks[1]["rho"] == pytest.approx(0.8, abs=1e-9) and rep.blocks[1]["extrapolated"]
    area0, vol0 = total_area(x_start, ves.faces), enclosed_volume(x_start, ves.faces)
    assert abs(total_area(rep.state, ves.faces) / area0 - 1) < 1e-12
    assert abs(enclosed_volume(rep.state, ves.faces) / vol0 - 1) < 1e-12
    assert np.abs(rep.state - target).max() < 1e-3 < np.abs(rot(0.3) - target).max()
    with pytest.raises(ValueError, match="periodic flow"):
        settle_limit_cycle(ves, bisolver.PlanarExtension(Ca=1.0))


def test_run_config_validates_the_settle_options():
    from bisolver.analysis.boundaries import RunConfig

    assert RunConfig(settle_blocks=3).settle_cycles == 5
    with pytest.raises(ValueError, match="settle_blocks"):
        RunConfig(settle_blocks=-1)
    with pytest.raises(ValueError, match="settle_cycles"):
        RunConfig(settle_blocks=2, settle_cycles=0)
    with pytest.raises(ValueError, match="block to block"):
        RunConfig(settle_blocks=1)
