"""Mesh quality and robustness under strong LAOE: the curvature-fit guard, the clear error
when a step cannot be controlled, and the strong-flow runs that used to collapse
(nu = 0.85, LAOE Ca = 28.8, De = 6.4, level 2; docs/solver.md). Long runs are slow."""
import numpy as np
import pytest

import bisolver
from bisolver.surface.curvature import fitted_curvature
from bisolver import SolverSettings, Stepper, simulate
from bisolver import SimulationError
from bisolver.surface.mesh_quality import fit_normal_deviation_deg, guarded_curvature

ANGLE_BOUND_DEG = 15.0   # measured minimum over 10 strong cycles at level 2: see the slow test


def test_guard_leaves_a_resolved_mesh_alone():
    v, f = bisolver.icosphere(3)
    fit, nbad = guarded_curvature(v, f)
    ref = fitted_curvature(v, f)
    assert nbad == 0
    assert np.array_equal(fit.H, ref.H) and np.array_equal(fit.normals, ref.normals)
    assert np.abs(fit.H - 1.0).max() < 1e-2


def test_guard_replaces_folded_fits_at_a_sharp_tip():
    """A 6:1 prolate spheroid at level 2: the tip's radius of curvature (b^2/a = 0.08) is
    far below the 2-ring radius, so the 2-ring graph folds over there; the guard swaps those
    fits for the local 1-ring fit, whose normals agree with the mesh normals."""
    v, f = bisolver.icosphere(2)
    v = v * np.array([3.0, 0.5, 0.5])
    raw = fitted_curvature(v, f)
    dev_raw = fit_normal_deviation_deg(v, f, raw)
    fit, nbad = guarded_curvature(v, f, tolerance_deg=25.0)
    assert nbad > 0 and dev_raw.max() > 25.0
    bad = dev_raw > 25.0
    assert fit_normal_deviation_deg(v, f, fit)[bad].max() < 25.0
    assert np.all(np.isfinite(fit.H)) and np.all(np.isfinite(fit.laplacian_H))
    far = np.abs(v[:, 0]) < 0.5        # the flank, far from the tips, keeps the accurate fit
    assert np.array_equal(fit.H[far], raw.H[far])
    with pytest.raises(ValueError, match="tolerance_deg"):
        guarded_curvature(v, f, tolerance_deg=0.0)


def test_blended_guard_lets_a_coarse_relaxed_vesicle_take_long_steps():
    """A relaxed nu = 0.8 vesicle at level 2 has tip vertices near the fit tolerance. With a
    hard switch their fallback toggled from step to step, the bending force jumped and the
    error control held dt near 4e-4 (measured: 1802 steps for 0.5 time units at Ca = 1);
    with the blend the run takes ~40 steps and the step reaches dt_max."""
    v = bisolver.make_vesicle(nu=0.8, level=2, shape="prolate", relax=True)
    tr = simulate(v, bisolver.LAOE(Ca=1.0, De=1.0), t_end=0.5)
    assert tr.attrs["steps"] < 150, tr.attrs["steps"]
    assert np.max(np.diff(tr.t)) > 0.02
    dA, dV = tr.drift()
    assert abs(dA) < 1e-6 and abs(dV) < 1e-6
    assert 0.3 < tr.D.min() and tr.D.max() < 0.6      # a mild flow: it pulsates near its rest shape


def test_uncontrollable_step_raises_simulation_error():
    """A step the error control rejects at dt_min stops the run with the time, dt and reason
    (before, it was accepted silently)."""
    ves = bisolver.make_vesicle(0.9, level=2, relax=False)
    s = SolverSettings(tol=1e-12, dt_initial=1e-3, dt_min=1e-3, dt_max=1e-3)
    with pytest.raises(SimulationError, match="dt_min") as info:
        simulate(ves, bisolver.LAOE(10.0, 1.0), t_end=0.01, settings=s)
    assert info.value.t > 0 and info.value.dt == pytest.approx(1e-3)
    assert isinstance(info.value, RuntimeError)
    assert bisolver.SimulationError is SimulationError


@pytest.fixture(scope="module")
def nu085_level2():
    return bisolver.make_vesicle(0.85, level=2)


def test_strong_laoe_half_cycle_keeps_the_mesh(nu085_level2):
    """The compressional half cycle of the strong LAOE (Ca = 28.8, De = 6.4, the paper's
    wrinkling case) at level 2: triangles stay above the angle bound, area and volume kept."""
    tr = simulate(nu085_level2, bisolver.LAOE(28.8, 6.4), t_end=0.5 / 6.4)
    assert tr.attrs["min_angle_deg"] > ANGLE_BOUND_DEG
    assert max(tr.drift()) < 1e-4
    assert tr.D.min() < -0.3   # it was squeezed strongly along x (compressional first half)


@pytest.mark.slow
def test_strong_laoe_ten_cycles_level2(nu085_level2):
    """The run that used to collapse after ~1.8 cycles (nu = 0.85, Ca = 28.8, De = 6.4):
    ten cycles complete at level 2, with area/volume kept and the angles bounded
    (3050 steps; 93 s on an idle machine, 230 s at load 5)."""
    tr = simulate(nu085_level2, bisolver.LAOE(28.8, 6.4), t_end=10 / 6.4)
    assert tr.t[-1] == pytest.approx(10 / 6.4)
    assert max(tr.drift()) < 1e-4
    assert tr.attrs["min_angle_deg"] > ANGLE_BOUND_DEG
    assert tr.D.min() < -0.3 and tr.D.max() > 0.3      # the flips happened every half cycle
    assert np.all(np.isfinite(tr.N1))


@pytest.mark.slow
@pytest.mark.parametrize("Ca, lam, t_end", [(100.0, 1.0, 0.025), (300.0, 1.0, 0.025), (28.8, 0.1, 0.3125),
                                             (28.8, 10.0, 0.3125)])
def test_hard_cases_level2(nu085_level2, Ca, lam, t_end):
    """Hard cases at level 2: Ca = 100 and 300 for a quarter cycle at De = 10, and two cycles
    of the strong LAOE at lam = 0.1 and 10: they complete with conserved area and volume."""
    De = 10.0 if Ca > 50 else 6.4
    tr = simulate(nu085_level2, bisolver.LAOE(Ca, De), lam=lam, t_end=t_end)
    assert tr.t[-1] == pytest.approx(t_end)
    assert max(tr.drift()) < 1e-4
    assert tr.attrs["min_angle_deg"] > ANGLE_BOUND_DEG


def test_fixed_step_that_tangles_the_mesh_raises():
    """A fixed dt = 0.01 at Ca = 1000 tangles the level-2 mesh in one step (area and volume
    no longer restorable): the run stops with SimulationError instead of returning it."""
    ves = bisolver.make_vesicle(0.9, level=2)
    with pytest.raises(SimulationError, match="tangled|flipped"):
        simulate(ves, bisolver.LAOE(1000.0, 1.0), t_end=0.05, dt=0.01)


def test_check_new_mesh_detects_a_flipped_triangle():
    from bisolver.dynamics.mesh_motion import check_new_mesh
    from bisolver.surface.geometry import enclosed_volume, total_area
    v, f = bisolver.icosphere(2)
    A, V = total_area(v, f), enclosed_volume(v, f)
    check_new_mesh(v, v.copy(), f, A, V, 0.0, 1e-3)           # an unchanged mesh passes
    w = v.copy()
    i = f[0, 0]
    w[i] = -0.5 * v[i]                                       # push a vertex through the centre
    with pytest.raises(SimulationError, match="flipped"):
        check_new_mesh(v, w, f, A, V, 0.1, 1e-3)
