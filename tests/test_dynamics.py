"""Vesicle dynamics end to end: spurious velocities at rest, conservation, time-step
convergence and scheme agreement, resume, the Stepper, errors. Long runs are marked slow."""
import numpy as np
import pytest

import bisolver
from bisolver import SolverSettings, Stepper, simulate
from bisolver.surface.vesicle import Vesicle


@pytest.fixture(scope="module")
def relaxed2():
    return bisolver.make_vesicle(0.9, level=2)


def test_sphere_at_rest_has_no_spurious_velocity():
    v, f = bisolver.icosphere(3)
    ev = Stepper(Vesicle(vertices=v, faces=f)).evaluate(np.zeros((3, 3)))
    assert np.abs(ev.sol.u).max() < 1e-3


def test_relaxed_equilibrium_stays_put(relaxed2):
    """The surface layer's relaxed shape (nu = 0.9, level 2) under no flow: its spurious
    velocity (a mismatch of discrete equilibria, O(h)) is a fraction of the relaxation velocity
    of the unrelaxed spheroid, decays, and the shape barely moves."""
    st = Stepper(relaxed2)
    u0 = np.abs(st.evaluate(np.zeros((3, 3))).normal_velocity).max()
    u_spheroid = np.abs(Stepper(bisolver.make_vesicle(0.9, level=2, relax=False)).evaluate(
        np.zeros((3, 3))).normal_velocity).max()
    assert u0 < 0.25 * u_spheroid
    out = st.advance(np.zeros((3, 3)), 0.0, 0.3)
    u1 = np.abs(st.evaluate(np.zeros((3, 3))).normal_velocity).max()
    assert u1 < 0.5 * u0
    assert abs(out.vesicle.deformation() - relaxed2.deformation()) < 0.01
    assert np.abs(out.vesicle.vertices - relaxed2.vertices).max() < 0.05


def test_time_step_convergence_first_order_and_schemes_agree():
    """Planar extension Ca = 2 from a nu = 0.95 spheroid (level 2), D(t = 0.04) at fixed
    dt = 4, 2, 1 e-3: observed order ~1 for both schemes, and they agree at small dt."""
    v = bisolver.make_vesicle(0.95, level=2, relax=False)
    flow = bisolver.PlanarExtension(2.0)
    D = {}
    for scheme in ("explicit", "semi-implicit"):
        for dt in (0.004, 0.002, 0.001):
            D[scheme, dt] = simulate(v, flow, t_end=0.04, dt=dt, scheme=scheme).D[-1]
        e1 = D[scheme, 0.004] - D[scheme, 0.002]
        e2 = D[scheme, 0.002] - D[scheme, 0.001]
        assert 0.8 < np.log2(e1 / e2) < 1.3
    assert abs(D["semi-implicit", 0.001] - D["explicit", 0.001]) < 1e-4
    assert D["semi-implicit", 0.001] > v.deformation()  # extension along x stretches it


def test_sbdf2_is_second_order_and_agrees_with_extrapolated_euler():
    """The same case with the second-order scheme (implicit factor 2, its default): observed
    order ~2 at fixed dt = 4, 2, 1 e-3, D(0.04) equal to the Richardson extrapolation
    2 D(dt) - D(2 dt) of the Euler runs to a tenth of Euler's own error at dt = 1e-3, and its
    own error there (e2 / 3 for order 2) under a fifth of Euler's. Without the tangential mesh
    relaxation, a first-order re-parametrisation (with it, the D differences at dt 2e-3 ->
    1e-3 shrink only 2x, at the 2e-6 level: a mesh-distribution effect, not time error)."""
    v = bisolver.make_vesicle(0.95, level=2, relax=False)
    flow = bisolver.PlanarExtension(2.0)
    D = {}
    for scheme in ("sbdf2", "semi-implicit"):
        s = SolverSettings(scheme=scheme, relax_rate=0.0)
        for dt in (0.004, 0.002, 0.001):
            D[scheme, dt] = simulate(v, flow, t_end=0.04, dt=dt, settings=s).D[-1]
    e1 = D["sbdf2", 0.004] - D["sbdf2", 0.002]
    e2 = D["sbdf2", 0.002] - D["sbdf2", 0.001]
    assert 1.7 < np.log2(e1 / e2) < 2.4
    euler_err = abs(D["semi-implicit", 0.002] - D["semi-implicit", 0.001])
    richardson = 2 * D["semi-implicit", 0.001] - D["semi-implicit", 0.002]
    assert abs(D["sbdf2", 0.001] - richardson) < 0.1 * euler_err
    assert abs(e2) / 3 < 0.2 * euler_err


def test_conservation_laoe_short(relaxed2):
    """nu = 0.9, LAOE(Ca = 10, De = 1), a quarter cycle at level 2: area and volume drift
    below 1e-4 (the constraint plus the flux bordering; the projection removes the rest)."""
    tr = simulate(relaxed2, bisolver.LAOE(10.0, 1.0), t_end=0.25)
    dA, dV = tr.drift()
    assert dA < 1e-4 and dV < 1e-4
    assert tr.D.min() < relaxed2.deformation() - 0.05  # x is compressional first
    assert np.all(np.isfinite(tr.N1)) and tr.attrs["min_angle_deg"] > 15


@pytest.mark.slow
def test_conservation_laoe_two_cycles_level3():
    v = bisolver.make_vesicle(0.9, level=3)
    tr = simulate(v, bisolver.LAOE(10.0, 1.0), t_end=2.0)
    dA, dV = tr.drift()
    assert dA < 1e-4 and dV < 1e-4
    # mesh quality is monitored, not guaranteed: measured 9.8 degrees after two cycles
    # (known weakness, docs/solver.md); below 5 the quadrature would no longer be trusted
    assert tr.attrs["min_angle_deg"] > 5


@pytest.mark.parametrize("scheme", ["semi-implicit", "sbdf2"])
def test_resume_continues_to_the_same_result(tmp_path, scheme):
    v = bisolver.make_vesicle(0.95, level=2, relax=False)
    flow = bisolver.PlanarExtension(2.0)
    s = SolverSettings(scheme=scheme, checkpoint_every=3, refactor_every=3)
    full = simulate(v, flow, t_end=0.02, tol=2e-4, settings=s, output=tmp_path / "full.h5")
    path = tmp_path / "killed.h5"
    simulate(v, flow, t_end=0.02, tol=2e-4, settings=s, output=path, max_steps=5)  # "killed"
    resumed = simulate(v, flow, t_end=0.02, tol=2e-4, settings=s, output=path, resume=True)
    assert len(resumed.t) == len(full.t)
    assert np.allclose(resumed.t, full.t, rtol=0, atol=1e-14)
    assert np.allclose(resumed.D, full.D, rtol=0, atol=1e-12)
    assert np.allclose(resumed.S, full.S, rtol=0, atol=1e-10)
    back = bisolver.Trajectory.from_hdf5(path)
    assert np.allclose(back.D, full.D, rtol=0, atol=1e-12)
    assert back.attrs["solver_checkpoint_every"] == 3


def test_resume_carries_the_step_ceiling(tmp_path):
    """A run whose steps the ceiling holds (a first step too long for tol, so that the second is
    rejected) resumes to the uninterrupted result: the ceiling is in the checkpoint."""
    v = bisolver.make_vesicle(0.95, level=2, relax=False)
    flow = bisolver.PlanarExtension(2.0)
    s = SolverSettings(checkpoint_every=3, refactor_every=3, step_ceiling=0.9, dt_initial=0.004)
    full = simulate(v, flow, t_end=0.02, tol=2e-6, settings=s, output=tmp_path / "full.h5")
    assert full.attrs["rejected_error_steps"] >= 1
    path = tmp_path / "killed.h5"
    simulate(v, flow, t_end=0.02, tol=2e-6, settings=s, output=path, max_steps=7)  # "killed"
    with __import__("h5py").File(path, "r") as h:
        assert np.isfinite(h["checkpoint"].attrs["dt_ceiling"])   # the ceiling acts where the run resumes
    resumed = simulate(v, flow, t_end=0.02, tol=2e-6, settings=s, output=path, resume=True)
    np.testing.assert_array_equal(resumed.t, full.t)
    np.testing.assert_array_equal(resumed.D, full.D)


@pytest.mark.parametrize("scheme", ["semi-implicit", "sbdf2"])
def test_stepper_chunks_match_one_call(scheme):
    """A control loop advancing in short chunks follows the same path as one long call."""
    v = bisolver.make_vesicle(0.95, level=2, relax=False)
    g = 3.0 * np.diag([1.0, -1.0, 0.0])
    one = Stepper(v, settings=SolverSettings(scheme=scheme)).advance(g, 0.0, 0.02)
    st = Stepper(v, settings=SolverSettings(scheme=scheme))
    for k in range(8):
        out = st.advance(lambda t: g, k * 0.0025, (k + 1) * 0.0025)
    assert abs(out.t - 0.02) < 1e-12
    assert abs(out.vesicle.deformation() - one.vesicle.deformation()) < 2e-4
    assert np.allclose(out.stresslet_per_volume, one.stresslet_per_volume, atol=0.05 * np.abs(one.stresslet_per_volume).max())


def test_bad_parameters():
    v = bisolver.make_vesicle(0.95, level=1, relax=False)
    flow = bisolver.PlanarExtension(1.0)
    with pytest.raises(ValueError, match="t_end"):
        simulate(v, flow, t_end=-1.0)
    with pytest.raises(ValueError, match="lam"):
        simulate(v, flow, lam=-0.5, t_end=0.1)
    with pytest.raises(ValueError, match="scheme"):
        simulate(v, flow, t_end=0.1, scheme="rk4")
    with pytest.raises(ValueError, match="dt"):
        simulate(v, flow, t_end=0.1, dt=0.0)
    with pytest.raises(ValueError, match="resume"):
        simulate(v, flow, t_end=0.1, resume=True)
    with pytest.raises(ValueError, match="t1 > t0"):
        Stepper(v).advance(np.zeros((3, 3)), 1.0, 0.5)
    for bad in (-1e-3, 5.0):
        with pytest.raises(ValueError, match=r"fit_ridge must be in \[0, 1\]"):
            SolverSettings(fit_ridge=bad)
    with pytest.raises(ValueError, match="single_layer_dtype must be 'float32' or 'float64'"):
        SolverSettings(single_layer_dtype="float16")


def test_single_precision_single_layer_leaves_the_dynamics_unchanged():
    """S stored in float32 (default) against float64: a level-2 nu = 0.9 vesicle in strong
    LAOE over a quarter cycle, D and N1 the same to 1e-5 (the quadrature error is ~1e-3)."""
    v = bisolver.make_vesicle(0.9, level=2)
    flow = bisolver.LAOE(20.0, 2.0)
    runs = [simulate(v, flow, t_end=0.125, settings=SolverSettings(single_layer_dtype=d)) for d in ("float64", "float32")]
    t = np.linspace(0.0, 0.125, 50)
    for name in ("D", "N1"):
        a, b = (np.interp(t, r.t, getattr(r, name)) for r in runs)
        assert np.abs(a - b).max() < 1e-5 * max(1.0, np.abs(a).max())
    assert np.ptp(np.interp(t, runs[0].t, runs[0].D)) > 0.05   # the vesicle did deform


@pytest.mark.slow
def test_mesh_convergence_of_D():
    """D(t = 0.1) in planar extension Ca = 2 (nu = 0.95 spheroid) at levels 2, 3, 4:
    differences shrink with an observed order > 1."""
    D = []
    for level in (2, 3, 4):
        v = bisolver.make_vesicle(0.95, level=level, relax=False)
        D.append(simulate(v, bisolver.PlanarExtension(2.0), t_end=0.1, tol=1e-4).D[-1])
    e1, e2 = abs(D[0] - D[1]), abs(D[1] - D[2])
    assert e2 < e1 and np.log2(e1 / e2) > 1.0


def test_viscosity_contrast_slows_the_deformation():
    """Planar extension from a nu = 0.95 spheroid (level 2): the deformation gained by
    t = 0.05 decreases with lam, as the quasi-spherical factor 1/(32 + 23 lam) says; the
    lam != 1 runs (deflated GMRES) conserve area and volume too."""
    v = bisolver.make_vesicle(0.95, level=2, relax=False)
    gain = {}
    for lam in (0.1, 1.0, 10.0):
        tr = simulate(v, bisolver.PlanarExtension(2.0), lam=lam, t_end=0.05)
        gain[lam] = tr.D[-1] - tr.D[0]
        assert max(tr.drift()) < 1e-10
    assert gain[0.1] > gain[1.0] > gain[10.0] > 0


def test_vesicle_is_simulated_at_the_stagnation_point():
    """The far field is taken about the vesicle's centroid (the trap holds it at the stagnation
    point): an offset vesicle keeps its place and has the same D(t) and N1(t) as a centred one
    (measured: 4e-14 and 2e-12). Before, the centroid followed dx_c/dt = E x_c, and round-off
    offsets grew as exp(Ca / (pi De)) per half cycle (e^95 at Ca = 300: the Ca = 300 run crawled).
    S in double and a fresh LU every step (direct solves) here: the single-precision S and
    lagged preconditioner round differently at shifted coordinates, and D then agrees only to
    the GMRES tolerance (3e-8), which says nothing about the far field."""
    v = bisolver.make_vesicle(nu=0.85, level=2, shape="prolate", relax=True)
    flow = bisolver.LAOE(Ca=10.0, De=1.0)
    shift = np.array([0.3, -0.2, 0.1])
    double = SolverSettings(single_layer_dtype="float64", refactor_every=1)
    a = bisolver.simulate(v, flow, t_end=0.2, settings=double)
    moved = bisolver.Vesicle(vertices=np.asarray(v.vertices) + shift, faces=np.asarray(v.faces))
    stepper = Stepper(moved, 1.0, SolverSettings())
    b = bisolver.simulate(moved, flow, t_end=0.2, settings=double)
    assert len(a.t) == len(b.t)
    assert np.abs(a.D - b.D).max() < 1e-10 and np.abs(a.N1 - b.N1).max() < 1e-9 * np.abs(a.N1).max()
    stepper.advance(flow, 0.0, 0.2)
    c0 = moved.centroid()
    c1 = bisolver.Vesicle(vertices=stepper.state.vertices, faces=np.asarray(v.faces)).centroid()
    assert np.linalg.norm(c1 - c0) < 1e-3      # E x_c would have carried it ~0.3 along y


def test_pi_step_control():
    """sbdf2's PI controller (schemes.pi_step_factor, Gustafsson 1991): without a previous
    estimate it is the I controller; with one it shrinks the step when the error grows and lets
    it grow when the error falls, more than the I controller alone would; both within
    [MIN_STEP_FACTOR, max_growth]."""
    from bisolver.dynamics.schemes import MIN_STEP_FACTOR, PI_K_I, PI_K_P, pi_step_factor, step_factor
    tol = 1e-3
    assert pi_step_factor(tol, 2e-4, 0.0, 2, 0.8, 1.5) == step_factor(tol, 2e-4, 2, 0.8, 1.5)
    steady = pi_step_factor(tol, 5e-4, 5e-4, 2, 0.8, 1.5)
    assert steady == pytest.approx(0.8 * 2.0 ** (PI_K_I / 3))
    assert pi_step_factor(tol, 5e-4, 1e-4, 2, 0.8, 1.5) < steady < pi_step_factor(tol, 5e-4, 1e-3, 2, 0.8, 1.5)
    assert pi_step_factor(tol, 1e-12, 1.0, 2, 0.8, 1.5) == 1.5
    assert pi_step_factor(tol, 1.0, 1e-12, 2, 0.8, 1.5) == MIN_STEP_FACTOR
    assert PI_K_P > 0


def test_the_step_control_state_survives_a_checkpoint():
    """err_prev (the PI controller's memory) is checkpointed, so a resumed run proposes the
    same steps as the uninterrupted one (test_resume_continues_to_the_same_result checks D)."""
    v = bisolver.make_vesicle(nu=0.9, level=2)
    st = bisolver.Stepper(v, settings=bisolver.SolverSettings(tol=1e-4))
    for _ in range(4):
        st.step(bisolver.LAOE(Ca=5.0, De=1.0).grad, 1.0)
    s = st._state
    assert s.err_prev > 0
    back = type(s).from_checkpoint(s.checkpoint())
    assert back.err_prev == s.err_prev and back.dt == s.dt
