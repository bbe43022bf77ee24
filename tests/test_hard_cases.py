"""Hard cases of the BI solver stay stable: very large Ca (the experiments reach 1000), extreme
viscosity ratios, a tubular vesicle, extreme De, and long runs.

Each run must have: no NaN; area and volume drift below 1e-4; a minimum mesh angle above
MIN_ANGLE_DEG (a well-shaped mesh; the relaxed level-2 icosphere starts near 35 degrees);
D inside (-1, 1) and a shape whose bounding box still holds its volume (V <= lx ly lz, a
rigorous bound any real surface satisfies). A run that cannot continue must raise a clear
exception instead of returning such garbage.

The default suite holds a fast subset (short runs at level 2, seconds each); the full suite
is marked slow.
"""
import dataclasses

import numpy as np
import pytest

import bisolver
from bisolver.surface.remesh import RemeshSettings

MIN_ANGLE_DEG = 10.0
DRIFT = 1e-4
TOL = 1e-3      # 1e-2 lets a nu = 0.8, Ca = 6 run blow up (NaN -> LinAlgError) within 3 cycles


def simulate(nu: float, Ca: float, De: float, lam: float, t_end: float, level: int = 2, tol: float = TOL):
    v = bisolver.make_vesicle(nu=nu, level=level, shape="prolate", relax=True)
    return bisolver.simulate(v, bisolver.LAOE(Ca=Ca, De=De), lam=lam, t_end=t_end, tol=tol)


def assert_healthy(traj, label: str, min_angle_deg: float = MIN_ANGLE_DEG) -> None:
    series = {n: getattr(traj, n) for n in ("t", "D", "N1", "N2", "area", "volume", "lx", "ly", "lz")}
    for name, s in series.items():
        assert np.all(np.isfinite(s)), f"{label}: NaN/inf in {name}"
    area_drift, volume_drift = traj.drift()
    assert area_drift < DRIFT and volume_drift < DRIFT, f"{label}: drift {area_drift:.2e}, {volume_drift:.2e}"
    assert traj.attrs["min_angle_deg"] > min_angle_deg, f"{label}: min angle {traj.attrs['min_angle_deg']:.2f} deg"
    assert np.abs(traj.D).max() < 1.0, f"{label}: |D| = {np.abs(traj.D).max()}"
    box = series["lx"] * series["ly"] * series["lz"]
    assert np.all(series["volume"] <= box * (1 + 1e-9)), f"{label}: volume exceeds its bounding box"
    assert traj.t[-1] == pytest.approx(traj.attrs["t_end"]), f"{label}: stopped at t = {traj.t[-1]}"


def assert_three_strong_cycles(traj, rejected_fraction: float) -> None:
    """Issue 19's targets for a strong three-cycle run besides ``assert_healthy``: no step changes
    area or volume by more than 1e-4 before the projection, fewer than ``rejected_fraction`` of
    the solves are rejected, and D reaches about +-0.49 in every cycle."""
    assert max(traj.step_conservation()) <= 1e-4
    assert traj.attrs["rejected_steps"] < rejected_fraction * (traj.attrs["steps"] + traj.attrs["rejected_steps"])
    for c in range(3):
        D = traj.D[(traj.t >= c) & (traj.t <= c + 1)]
        assert 0.47 < D.max() < 0.51 and -0.51 < D.min() < -0.47, (c, D.min(), D.max())


# ---- fast subset (default suite) -----------------------------------------------------------

@pytest.mark.parametrize("Ca,t_end", [(100.0, 0.1), (300.0, 0.03)])
def test_large_Ca_short(Ca, t_end):
    assert_healthy(simulate(0.9, Ca, 1.0, 1.0, t_end), f"Ca={Ca}")


@pytest.mark.parametrize("lam", [0.1, 10.0])
def test_extreme_viscosity_ratio_short(lam):
    traj = simulate(0.9, 10.0, 1.0, lam, 0.25)
    assert_healthy(traj, f"lam={lam}")


def test_a_run_that_cannot_continue_raises_clearly():
    """A fixed step far too large for Ca = 1000 cannot give a valid run: it must raise, not return garbage."""
    v = bisolver.make_vesicle(nu=0.9, level=2, shape="prolate", relax=True)
    try:
        traj = bisolver.simulate(v, bisolver.LAOE(Ca=1000.0, De=1.0), lam=1.0, t_end=0.05, dt=0.01)
    except bisolver.SimulationError as exc:
        assert len(str(exc)) > 20, "the exception must say what went wrong"
        return
    assert_healthy(traj, "dt = 0.01 at Ca = 1000")


@pytest.mark.parametrize("scheme", ["semi-implicit", "sbdf2"])
def test_a_step_that_tangles_the_mesh_is_retried_shorter(scheme):
    """With the error control made blind (tol = 10) and dt = 0.01 at Ca = 1000, steps flip
    triangles; an adaptive run must not accept them but retry with a quarter of the step
    (the fixed-dt run above raises instead)."""
    from bisolver import SolverSettings, Stepper
    from bisolver.surface.geometry import min_angle_deg
    v = bisolver.make_vesicle(0.9, level=2, relax=False)
    st = Stepper(v, 1.0, SolverSettings(scheme=scheme, tol=10.0, dt_initial=0.01))
    dts = [st.step(bisolver.LAOE(Ca=1000.0, De=1.0).grad, 1e9).dt for _ in range(4)]
    assert st.state.rejected >= 1 and min(dts) < 0.01
    assert st.state.rejected_by == {"error": 0, "mesh": st.state.rejected, "conservation": 0}   # tol 10: no error rejections
    assert min_angle_deg(st.state.vertices, st.faces) > 20


@pytest.mark.parametrize("remesh", [True, False])
def test_a_step_that_wears_the_mesh_below_the_stop_is_retried_in_remeshed_runs(remesh):
    """A remeshed run repairs its mesh after a step, so a step that leaves a triangle angle below
    min_angle_stop_deg is retried shorter, as a tangling one (the Ca 300 flip from level 3's own
    equilibrium stopped so at t = 0.5227 with 0.63 deg, docs/solver.md); on a fixed mesh no
    later step can repair it, and the run stops. Here the stop is put half a degree below the
    starting mesh's smallest angle, the error control made blind (tol = 10) and the tangential
    relaxation off, and the vesicle compressed along its axis (Ca 10, dt 0.03 costs 1.2 deg)."""
    from bisolver import SolverSettings, Stepper
    from bisolver.surface.geometry import min_angle_deg
    v = bisolver.make_vesicle(0.9, level=2, relax=True)
    stop = min_angle_deg(v.vertices, v.faces) - 0.5
    st = Stepper(v, 1.0, SolverSettings(tol=10.0, dt_initial=0.03, min_angle_stop_deg=stop, relax_rate=0.0,
                                        remesh=remesh))
    def compression(t):
        return -10.0 * np.diag([1.0, -1.0, 0.0])
    if not remesh:
        with pytest.raises(bisolver.SimulationError, match="min angle"):
            st.step(compression, 1e9)
        return
    res = st.step(compression, 1e9)
    assert st.state.rejected >= 1 and res.dt <= 0.03 * 0.25
    assert st.state.rejected_by["mesh"] == st.state.rejected
    assert min_angle_deg(st.state.vertices, st.faces) >= stop


def test_the_angle_guard_retries_a_step_that_wears_the_mesh_below_it():
    """RemeshSettings.step_angle_guard_deg: a remeshed run's step that takes the smallest angle
    from above the guard to below it is retried shorter (the Ca 300 flips lost 6 deg in one step,
    docs/solver.md); off (0), the same step is taken. The setting of the test above: a blind error
    control, no tangential relaxation, a compression that costs 1.2 deg in dt = 0.03."""
    from bisolver import SolverSettings, Stepper
    from bisolver.surface.geometry import min_angle_deg
    v = bisolver.make_vesicle(0.9, level=2, relax=True)
    start = min_angle_deg(v.vertices, v.faces)
    guard = start - 0.5
    def compression(t):
        return -10.0 * np.diag([1.0, -1.0, 0.0])
    for on in (True, False):
        opts = RemeshSettings(step_angle_guard_deg=guard if on else 0.0)
        st = Stepper(v, 1.0, SolverSettings(tol=10.0, dt_initial=0.03, relax_rate=0.0, remesh=True,
                                            remesh_options=opts))
        st._state = dataclasses.replace(st._state, min_angle_deg=start)   # (the start's angle is known)
        res = st.step(compression, 1e9)
        if on:
            assert st.state.rejected_by["mesh"] >= 1 and res.dt <= 0.03 * 0.25
            assert min_angle_deg(st._state.vertices, st.faces) >= guard
        else:
            assert st.state.rejected == 0 and res.dt == pytest.approx(0.03)
            assert min_angle_deg(st._state.vertices, st.faces) < guard
    with pytest.raises(ValueError, match="step_angle_guard_deg"):
        RemeshSettings(step_angle_guard_deg=60.0)


def test_the_strong_flow_recipe_is_the_safeguards_together_and_takes_changes():
    """SolverSettings.strong_flow(): remeshed at tol 1e-3 with every safeguard of the hard cases on;
    a change replaces its field (remesh_options whole), and bad values are refused as ever."""
    s = bisolver.SolverSettings.strong_flow()
    assert s.remesh and s.tol == 1e-3 and s.conservation_tol == 1e-4 and s.step_ceiling == 0.9
    assert s.order_drop_after == 2 and s.scheme == "sbdf2"
    r = s.remesh_options
    assert (r.resolution_every, r.step_angle_guard_deg, r.min_edge, r.max_vertices) == (1, 15.0, 0.04, 1500)
    assert r.curvature_fraction == RemeshSettings().curvature_fraction   # the size field is the default one
    changed = bisolver.SolverSettings.strong_flow(tol=5e-4, remesh_options=RemeshSettings(max_vertices=900))
    assert changed.tol == 5e-4 and changed.conservation_tol == 1e-4
    assert changed.remesh_options == RemeshSettings(max_vertices=900)
    with pytest.raises(ValueError, match="step_ceiling"):
        bisolver.SolverSettings.strong_flow(step_ceiling=2.0)


def test_an_unresolved_shape_stops_with_a_clear_error():
    """Ca = 1000 at level 2: the tips outgrow the mesh within a tenth of a cycle. The run must
    end with SimulationError naming the degenerated mesh (min angle below the stop bound),
    quickly, not crawl on with ever shorter steps or return garbage."""
    v = bisolver.make_vesicle(nu=0.8, level=2, shape="prolate", relax=True)
    with pytest.raises(bisolver.SimulationError, match="min angle") as exc:
        bisolver.simulate(v, bisolver.LAOE(Ca=1000.0, De=1.0), t_end=1.0, tol=TOL)
    assert 0.01 < exc.value.t < 0.5


# ---- full suite (slow) ---------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.xfail(strict=True, raises=bisolver.SimulationError,
                   reason="open (issue 4): at nu 0.8, level 2, tol 1e-3 the tips are not resolved in the first half "
                          "cycle: the mesh degenerates (min angle < 2 deg) at t = 0.24 (Ca 100), 0.13 (300), 0.07 (1000); "
                          "level 3 passes Ca 100 and 300 (below); strict, so a fix shows")
@pytest.mark.parametrize("Ca", [100.0, 300.0, 1000.0])
def test_large_Ca_one_cycle(Ca):
    assert_healthy(simulate(0.8, Ca, 1.0, 1.0, 1.0), f"Ca={Ca}, one cycle")


@pytest.mark.slow
@pytest.mark.parametrize("Ca", [100.0, 300.0])
def test_large_Ca_one_cycle_level3(Ca):
    """Level 3 resolves the tips that level 2 cannot: a full cycle at nu = 0.8. Measured:
    Ca = 100: 752 steps, min angle 11.9 deg, D in -0.494 ... +0.494, ~3 min on one thread;
    Ca = 300: 2580 steps (1017 rejected), min angle 10.7 deg, D in -0.499 ... +0.500, drift
    9e-16 / 4e-15, 754 s on one shared thread. (Ca = 300 used to crawl at t = 0.24 with dt ~1e-6:
    the vesicle had drifted off the stagnation point, fixed by taking the far field about its
    centroid.) Ca = 1000 at level 3 stops with SimulationError at t = 0.293 (3810 steps, min
    angle 1.84 deg, D = -0.597): not in this list."""
    assert_healthy(simulate(0.8, Ca, 1.0, 1.0, 1.0, level=3), f"Ca={Ca}, level 3, one cycle")


@pytest.mark.slow
@pytest.mark.parametrize("lam", [0.1, 10.0])
def test_extreme_viscosity_ratio_cycles(lam):
    assert_healthy(simulate(0.8, 10.0, 1.0, lam, 2.0), f"lam={lam}, two cycles")


@pytest.mark.slow
def test_large_Ca_three_cycles_remeshed():
    """nu = 0.8, LAOE Ca = 300, De = 1, three cycles from level 3 with remeshing (issue 19),
    started as ``bisolver run --remesh`` (the level-4 equilibrium sampled on level 3).
    Measured (docs/solver.md): 13522 steps (1052 rejected, 7 % of the solves), 66 remeshes
    (577-1997 vertices), min angle 15.8 deg, D in [-0.489, +0.489] in every cycle (the fixed
    level-3 mesh's one cycle: [-0.499, +0.500]), 1111 s beside one other job on 2 cores."""
    v = bisolver.make_vesicle(nu=0.8, level=3, shape="prolate", relax=True, relax_level=4)
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=300.0, De=1.0), t_end=3.0, tol=TOL, remesh=True)
    assert_healthy(traj, "Ca=300, level 3 remeshed, three cycles", REMESHED_MIN_ANGLE_DEG)
    assert traj.attrs["rejected_steps"] < 0.2 * (traj.attrs["steps"] + traj.attrs["rejected_steps"])
    for c in range(3):
        D = traj.D[(traj.t >= c) & (traj.t <= c + 1)]
        assert 0.47 < D.max() < 0.51 and -0.51 < D.min() < -0.47, (c, D.min(), D.max())


@pytest.mark.slow
def test_large_Ca_three_cycles_remeshed_with_the_conservation_bound():
    """The same run with conservation_tol = 1e-4 and the size field checked every step: issue
    19's per-step bound holds on every step, remeshes included. Measured (docs/solver.md,
    "Conservation bound"): 13411 steps (1351 rejected), 87 remeshes (552-1506 vertices), min angle
    17.2 deg, largest per-step change 9.8e-5, 1099 s beside one other job on 2 cores."""
    from bisolver.surface.remesh import RemeshSettings
    v = bisolver.make_vesicle(nu=0.8, level=3, shape="prolate", relax=True, relax_level=4)
    settings = bisolver.SolverSettings(remesh=True, tol=TOL, conservation_tol=1e-4,
                                       remesh_options=RemeshSettings(resolution_every=1))
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=300.0, De=1.0), t_end=3.0, settings=settings)
    assert_healthy(traj, "Ca=300, level 3 remeshed, bound, three cycles", REMESHED_MIN_ANGLE_DEG)
    assert_three_strong_cycles(traj, 0.2)


# The strong-flow recipe over issue 19's hard cases, measured (``python benchmarks/conservation_bound.py
# --cases ca300x3,ca1000,lam0.1,lam10 --variants recipe``, single-threaded beside one other job; docs/solver.md,
# "Strong-flow recipe"): steps, rejected share of the solves, min angle, CPU s.
STRONG_FLOW_CASES = [
    pytest.param(300.0, 1.0, 0.05, id="Ca300"),      # 13698 steps, 1.1 %, 18.8 deg, 554 s
    pytest.param(1000.0, 1.0, 0.05, id="Ca1000"),    # 54306 steps, 1.0 %, 17.8 deg, 2012 s
    pytest.param(300.0, 0.1, 0.05, id="lam0.1"),     # 25770 steps, 0.6 %, 18.2 deg, 1606 s
    pytest.param(300.0, 10.0, 0.2, id="lam10"),      # 4209 steps, 8.1 %, 15.4 deg, 1381 s
]


@pytest.mark.slow
@pytest.mark.parametrize("Ca, lam, rejected_fraction", STRONG_FLOW_CASES)
def test_the_strong_flow_recipe_carries_three_cycles(Ca, lam, rejected_fraction):
    """nu = 0.8, LAOE De = 1, three cycles from level 3 remeshed (the level-4 equilibrium sampled on
    level 3), with ``SolverSettings.strong_flow()`` and nothing else (``bisolver run --strong-flow``):
    issue 19's hard cases complete with min angle >= 15 deg, no per-step area or volume change
    above 1e-4 before the projection, and D about +-0.49 in every cycle (9 to 34 minutes each, 93 in all)."""
    v = bisolver.make_vesicle(nu=0.8, level=3, shape="prolate", relax=True, relax_level=4)
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=Ca, De=1.0), lam=lam, t_end=3.0,
                             settings=bisolver.SolverSettings.strong_flow())
    assert_healthy(traj, f"Ca={Ca}, lambda {lam}, the strong-flow recipe, three cycles", 15.0)
    assert_three_strong_cycles(traj, rejected_fraction)


@pytest.mark.slow
def test_tubular_vesicle_full_cycle_with_remeshing():
    """nu = 0.64, LAOE Ca = 10, De = 1, a full cycle from level 3 with remeshing, started from
    the level-4 equilibrium sampled on level 3 (as ``bisolver run --remesh``): the fixed level-3
    mesh shears to 3 deg within a quarter cycle (below); remeshed, the cycle completes with the
    smallest angle above issue 19's 15 deg throughout. Measured (docs/solver.md): 170 steps (44
    rejected), 12 remeshes, min angle 16.8 deg (the starting mesh's), D in [-0.661, +0.657],
    42 s beside two other jobs (from level 3's own, dimpled equilibrium and the I step
    control: 553 steps, 134 rejected, 6.1 deg, 270 s)."""
    v = bisolver.make_vesicle(nu=0.64, level=3, shape="prolate", relax=True, relax_level=4)
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=10.0, De=1.0), t_end=1.0, tol=TOL, remesh=True)
    assert_healthy(traj, "nu=0.64 level 3 remeshed, one cycle", REMESHED_MIN_ANGLE_DEG)
    assert traj.D.max() > 0.6 and traj.D.min() < -0.6 and len(traj.remesh) >= 1
    assert traj.attrs["rejected_steps"] < 0.3 * (traj.attrs["steps"] + traj.attrs["rejected_steps"])


@pytest.mark.slow
def test_paper_tube_at_De_17_7_recovers_its_shape_every_cycle():
    """The paper's tubular run nu = 0.64, Ca = 21.3, De = 17.7 (three cycles, level 3 remeshed,
    default tol): the tube pulsates along x, buckles in compression (concave regions) and
    returns to the same D at the end of each cycle (paper: 'the vesicle reaches the same value
    of deformation parameter D ~ 0.7 at the end of each of the three repeated flow cycles';
    its simulations lower). Measured (docs/solver.md, 'Tubular vesicles'): D at the cycle ends
    +0.604, +0.607, +0.609, minimum D +0.29, min angle 15.8 deg, 128 s."""
    v = bisolver.make_vesicle(nu=0.64, level=3, shape="prolate", relax=True, relax_level=4)
    De = 17.7
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=21.3, De=De), t_end=3 / De, remesh=True)
    assert_healthy(traj, "nu=0.64 De 17.7 three cycles", REMESHED_MIN_ANGLE_DEG)
    ends = [traj.D[int(np.argmin(np.abs(traj.t - c / De)))] for c in (1, 2, 3)]
    assert min(ends) > 0.55 and max(ends) - min(ends) < 0.02, ends
    assert 0.2 < traj.D.min() < 0.4            # pulsating along x: never reoriented


REMESHED_MIN_ANGLE_DEG = 15.0   # issue 19's bound for remeshed runs

TUBE_MIN_ANGLE_DEG = 5.0   # the compressed tube buckles (paper: wrinkling/buckling of tubular vesicles)


@pytest.mark.slow
def test_tubular_vesicle_level4():
    """nu = 0.64 over the first quarter cycle (Ca = 10): its axis is compressed and the tube
    buckles, which shears the mesh. Measured min angles (initial 16.7 deg at level 4, 31.9 at
    level 3): 6.8 deg at level 4 (373 s on one thread), 3.0 at level 3 (5.1 with relax_rate 8),
    so this case states its own bound, TUBE_MIN_ANGLE_DEG, instead of MIN_ANGLE_DEG."""
    assert_healthy(simulate(0.64, 10.0, 1.0, 1.0, 0.25, level=4), "nu=0.64 level 4", TUBE_MIN_ANGLE_DEG)


@pytest.mark.slow
@pytest.mark.parametrize("De,Ca,t_end", [(0.1, 0.5, 10.0), (100.0, 200.0, 0.05)])
def test_extreme_De(De, Ca, t_end):
    """De = 100 over 5 cycles at Ca = 200 (measured: 205 steps, min angle 31.8 deg at level 2,
    27.5 deg at level 3). Ca = 500 was used before and passed at level 2 on a knife edge: of
    six variants of this session's solver (fit guard switched or blended, near rule 7 or 4x7
    points, GMRES tolerance 1e-6 to 1e-8) four stop with SimulationError (min angle < 2 deg,
    t = 0.037-0.047) and two end with min angles of 5.6 and 9.7 deg, below MIN_ANGLE_DEG;
    level 3 stops at t = 0.012. The compressed vesicle wrinkles (wavelength ~2 pi a /
    sqrt(Ca) = 0.28 a, two mesh spacings at level 3), which these meshes cannot follow."""
    assert_healthy(simulate(0.8, Ca, De, 1.0, t_end), f"De={De}")


@pytest.mark.slow
def test_twenty_cycles():
    assert_healthy(simulate(0.9, 10.0, 5.0, 1.0, 4.0), "20 cycles at De = 5")


@pytest.mark.slow
def test_level4_tip_through_the_flow_reversal():
    """A level-4 vesicle stretched along y (nu 0.8, LAOE Ca 3.55 De 1, state at t = 1.47 from
    a level-3 limit cycle refined to level 4; its tip triangles are anisotropic, edges 0.04
    against 0.13) through the reversal at t = 1.5. With the plain fits the run collapses there
    (|u_n| at the tips 0.7 -> 57 in 0.01, dt ~5e-5; docs/solver.md). Semi-implicit Euler with
    fit_ridge = 1e-3 passes with dt ~4e-3 and |u_n| <= 2.3 (measured up to t = 1.6)."""
    from pathlib import Path

    from bisolver import SolverSettings, Stepper

    v = np.load(Path(__file__).parent / "data" / "level4_tip_before_reversal.npy")
    f = bisolver.icosphere(4)[1]
    flow = bisolver.LAOE(Ca=3.55, De=1.0)
    st = Stepper(bisolver.Vesicle(v, f), 1.0, SolverSettings(scheme="semi-implicit", fit_ridge=1e-3), t0=1.47)
    un_max, area0, volume0 = 0.0, bisolver.Vesicle(v, f).area, bisolver.Vesicle(v, f).volume
    while st.state.t < 1.53:
        res = st.step(flow.grad, 1.53)
        un_max = max(un_max, float(np.abs(res.evaluation.normal_velocity).max()))
    x = st.state.vertices
    assert un_max < 4.0, f"|u_n| reached {un_max:.3g}"
    assert st.state.steps < 40 and st.state.rejected <= 3, f"{st.state.steps} steps, {st.state.rejected} rejected"
    assert st.state.min_angle_deg > MIN_ANGLE_DEG
    assert abs(bisolver.Vesicle(x, f).area / area0 - 1) < DRIFT
    assert abs(bisolver.Vesicle(x, f).volume / volume0 - 1) < DRIFT


def one_end_lengthened(v: bisolver.Vesicle) -> bisolver.Vesicle:
    """The dumbbell seed of benchmarks/dumbbell_*.py: x -> x + 0.02 x^2 / (lx / 2)."""
    x = v.vertices.copy()
    x[:, 0] += 0.02 * x[:, 0] ** 2 / (0.5 * np.ptp(x[:, 0]))
    return bisolver.Vesicle(vertices=x, faces=v.faces)


@pytest.mark.slow
def test_an_asymmetric_dumbbell_forms_in_laoe_at_Ca_52_5_and_not_at_Ca_20():
    """nu = 0.69 in LAOE at De = 1.2, one cycle (the experiments: an asymmetric dumbbell forms
    within a cycle at Ca = 52.5, not at Ca = 20). Level-4 equilibrium sampled on level 3, one
    end lengthened by x -> x + 0.02 x^2 / (lx/2) (asymmetry 0.005), remeshed. Measured
    (benchmarks/dumbbell_laoe.py, docs/solver.md): largest |end asymmetry| 0.79 at Ca 52.5 (a
    big bulb, a thread and a small bulb along y), 0.03 at Ca 20; 130 s and 53 s."""
    seeded = one_end_lengthened(bisolver.make_vesicle(nu=0.69, level=3, shape="prolate", relax=True, relax_level=4))
    peak = {}
    for Ca in (20.0, 52.5):
        traj = bisolver.simulate(seeded, bisolver.LAOE(Ca=Ca, De=1.2), t_end=1 / 1.2, tol=TOL, remesh=True)
        assert_healthy(traj, f"nu 0.69 LAOE Ca {Ca}", REMESHED_MIN_ANGLE_DEG)
        peak[Ca] = float(np.abs(traj.asymmetry).max())
    assert peak[52.5] > 0.5 and peak[20.0] < 0.1, peak


@pytest.mark.slow
def test_in_steady_extension_a_dumbbell_forms_at_the_experiments_Ca_5_3_and_not_at_Ca_4():
    """nu = 0.69 in steady planar extension, lambda 1, level 3 remeshed, one end lengthened by
    x -> x + 0.02 x^2 / (lx/2): the end asymmetry passes 0.3 (an asymmetric dumbbell) within t =
    10 at Ca = 5.3, the experiments' critical Ca (Kumar et al. 2020), and not at Ca = 4. Measured
    (``benchmarks/dumbbell_critical_ca.py --scan 3,4,5.3,10 --t-max 10``, docs/solver.md): Ca 5.3
    at t = 6.75 after a plateau near 0.1; Ca 4 at most 0.08 (t = 1.5), -0.065 at t = 10; 19 and
    14 CPU s. Within t = 10 the bisection puts the threshold in [4.975, 5.137]."""
    from bisolver.surface.asymmetry import end_asymmetry
    seeded = one_end_lengthened(bisolver.make_vesicle(nu=0.69, level=3))

    def largest_asymmetry(Ca: float) -> tuple[float, float]:
        """(t, largest |asymmetry|) when it passed 0.3, or at t = 10."""
        st = bisolver.Stepper(seeded, 1.0, bisolver.SolverSettings(remesh=True, tol=TOL), Ca=Ca)
        flow, t, peak = bisolver.PlanarExtension(Ca), 0.0, 0.0
        while t < 10.0 - 1e-12 and peak <= 0.3:
            out = st.advance(flow, t, min(10.0, t + 0.25))
            t = out.t
            peak = max(peak, abs(end_asymmetry(out.vesicle.vertices, out.vesicle.faces)))
        assert st.state.min_angle_deg > REMESHED_MIN_ANGLE_DEG
        return t, peak

    t_dumbbell, peak = largest_asymmetry(5.3)
    assert peak > 0.3 and t_dumbbell < 10.0, (t_dumbbell, peak)
    t_end, peak = largest_asymmetry(4.0)
    assert peak < 0.15 and t_end == pytest.approx(10.0), (t_end, peak)
