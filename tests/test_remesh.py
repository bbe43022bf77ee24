"""Remeshing (issue 19): the mesh operations keep a closed genus-0 manifold and improve the
quality they target; a sphere stays a sphere; area and volume are restored; the stepper's
fields are carried over; a run the fixed mesh cannot finish goes on."""
from __future__ import annotations

import numpy as np
import pytest

import bisolver
from bisolver.dynamics.remeshing import interpolate, remesh_state
from bisolver.dynamics.step_loop import StepperState
from bisolver.surface.geometry import enclosed_volume, min_angle_deg, total_area
from bisolver.surface.mesh import euler_characteristic
from bisolver.surface.remesh import (RemeshSettings, _Mesh, remesh, resolution_ratio, target_edge_lengths,
                                     mean_edge_length)


def _valid(v, f):
    bisolver.surface.curvature.topology(len(v), f)   # raises unless closed and consistently oriented
    assert euler_characteristic(len(v), f) == 2
    assert np.bincount(f.reshape(-1), minlength=len(v)).min() >= 3


def test_split_collapse_flip_keep_a_valid_manifold():
    v, f = bisolver.icosphere(2)
    m = _Mesh(v, f)
    a, b = int(f[0, 0]), int(f[0, 1])
    assert m.split(a, b, 0.5 * (v[a] + v[b]))
    new = len(m.V) - 1
    for x in list(m.neighbours(new))[:1]:
        assert m.collapse(new, x, m.V[new], longest=10.0)
    flipped = 0
    for e in m.edges():
        if m.flip_improves(*e):
            m.flip(*e)
            flipped += 1
    v2, f2 = m.compact()
    _valid(v2, f2)
    assert len(v2) == len(v)   # one split, one collapse


def test_remesh_of_a_stretched_mesh_raises_the_smallest_angle_and_stays_on_the_surface():
    v, f = bisolver.icosphere(3)
    axes = np.array([3.0, 0.6, 0.6])
    ell = v * axes
    r = remesh(ell, f)
    _valid(r.vertices, r.faces)
    assert r.min_angle_before_deg < 12 and r.min_angle_after_deg > 20
    off = np.abs(np.sum((r.vertices / axes) ** 2, axis=1) - 1).max()
    assert off < 5e-3                       # on the smooth surface (the flat midpoints: ~1e-2)
    L_max = mean_edge_length(ell, f)
    ratio_after = resolution_ratio(r.vertices, r.faces, target_edge_lengths(r.vertices, r.faces, RemeshSettings(), L_max))
    ratio_before = resolution_ratio(ell, f, target_edge_lengths(ell, f, RemeshSettings(), L_max))
    assert ratio_after < ratio_before


def test_a_sphere_stays_a_sphere():
    v, f = bisolver.icosphere(3)
    r = remesh(v, f)
    _valid(r.vertices, r.faces)
    assert np.abs(np.linalg.norm(r.vertices, axis=1) - 1).max() < 1e-5
    assert abs(len(r.vertices) - len(v)) < 0.05 * len(v)


def test_remesh_state_restores_area_and_volume_and_carries_the_fields():
    ves = bisolver.make_vesicle(nu=0.85, level=3)
    v, f = ves.vertices * np.array([1.3, 0.9, 0.9]), ves.faces    # a stretched shape to remesh
    A0, V0 = total_area(v, f), enclosed_volume(v, f)
    field = v @ np.array([0.3, -0.2, 0.1])
    s = StepperState(t=0.5, vertices=v, dt=1e-3, area0=A0, volume0=V0, un_prev=field, dt_prev=1e-3,
                     vertices_prev=v - 1e-3 * v[:, [1, 2, 0]], un_prev2=2 * field, dt_prev2=1e-3, faces=f,
                     dt_ceiling=1e-7)
    new, f2, ev = remesh_state(s, f, RemeshSettings(curvature_fraction=0.25), mean_edge_length(v, f))
    _valid(new.vertices, f2)
    assert abs(total_area(new.vertices, f2) / A0 - 1) < 1e-12 and abs(enclosed_volume(new.vertices, f2) / V0 - 1) < 1e-12
    assert ev.n_before == len(v) and ev.n_after == len(new.vertices) and ev.min_angle_deg == new.min_angle_deg
    x = new.vertices
    assert new.un_prev is None and new.un_prev2 is None     # the error estimate restarts on the new mesh
    np.testing.assert_allclose(x - new.vertices_prev, 1e-3 * x[:, [1, 2, 0]], atol=1e-5)   # sbdf2's history carried
    assert new.factorization is None and new.t == s.t and new.steps == s.steps
    assert new.dt_ceiling == float("inf")   # the old mesh's stability limit does not bind the new one


def test_interpolation_is_exact_for_linear_fields_on_the_mesh():
    v, f = bisolver.icosphere(2)
    rng = np.random.default_rng(1)
    q = rng.integers(0, len(f), 40)
    w = rng.dirichlet([1, 1, 1], 40)
    pts = np.einsum("ij,ijk->ik", w, v[f[q]])                     # points on the facets
    vals = np.column_stack([v @ [1.0, 2.0, 3.0], v[:, 0] ** 2])
    got = interpolate(v, f, vals, pts)
    np.testing.assert_allclose(got[:, 0], pts @ [1.0, 2.0, 3.0], atol=1e-12)


def test_a_resting_equilibrium_stays_at_rest_through_a_remesh():
    ves = bisolver.make_vesicle(nu=0.9, level=3)
    st = bisolver.Stepper(ves, settings=bisolver.SolverSettings(remesh=True))
    before = np.abs(st.evaluate(np.zeros((3, 3))).sol.u).max()
    s = st._state
    new, f2, _ = remesh_state(s, st.faces, RemeshSettings(curvature_fraction=0.2), s.max_edge)
    after = np.abs(bisolver.Stepper(bisolver.Vesicle(new.vertices, f2)).evaluate(np.zeros((3, 3))).sol.u).max()
    assert after < max(5 * before, 0.05), (before, after)


def test_settings_are_validated():
    for kw in ({"curvature_fraction": 0}, {"min_edge": -1}, {"max_vertices": 3}, {"trigger_ratio": 1.0},
               {"passes": 0}, {"max_edge": 1e-4}):
        with pytest.raises(ValueError, match="remesh"):
            RemeshSettings(**kw)


def test_the_mesh_follows_a_strong_flow_past_where_the_fixed_mesh_stops():
    """nu 0.8 at level 2, LAOE Ca 100, De 1: the fixed mesh degenerates at t = 0.24
    (docs/solver.md); with remeshing the run passes t = 0.3 with a healthy mesh."""
    v = bisolver.make_vesicle(nu=0.8, level=2)
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=100.0, De=1.0), t_end=0.3, tol=1e-3,
                             settings=bisolver.SolverSettings(remesh=True))
    assert traj.t[-1] == pytest.approx(0.3)
    assert traj.attrs["min_angle_deg"] > 10 and len(traj.remesh) >= 1
    area, vol = traj.drift()
    assert area < 1e-4 and vol < 1e-4


def test_the_conservation_bound_holds_on_the_steps_right_after_a_remesh():
    """The same run with conservation_tol = 1e-4: no step, those right after a remesh included,
    leaves more than 1e-4 in area or volume before the projection (without the bound the
    largest are 1.2e-4 and 2.3e-4, docs/solver.md)."""
    v = bisolver.make_vesicle(nu=0.8, level=2)
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=100.0, De=1.0), t_end=0.3, tol=1e-3,
                             settings=bisolver.SolverSettings(remesh=True, conservation_tol=1e-4))
    assert traj.t[-1] == pytest.approx(0.3) and len(traj.remesh) >= 1
    assert max(traj.step_conservation()) <= 1e-4
    causes = [traj.attrs[f"rejected_{c}_steps"] for c in ("error", "mesh", "conservation")]
    assert causes[2] >= 1 and sum(causes) == traj.attrs["rejected_steps"]   # the bound acted, and is counted apart


def test_remeshed_runs_are_recorded_and_resume_across_remeshes(tmp_path):
    """Variable-N snapshots (shapes/<k>/...), remesh events in the file, and a run killed
    after its first remeshes resumes to the same result as an uninterrupted one."""
    v = bisolver.make_vesicle(nu=0.8, level=2)
    flow = bisolver.LAOE(Ca=100.0, De=1.0)
    kw = dict(t_end=0.06, tol=1e-3, remesh=True, snapshot_every=0.01,
              settings=bisolver.SolverSettings(checkpoint_every=5, refactor_every=5))
    ref = bisolver.simulate(v, flow, output=tmp_path / "ref.h5", **kw)
    assert len(ref.remesh) >= 2 and len({len(ref.shape(k).vertices) for k in range(len(ref.shape_t))}) >= 2
    back = bisolver.Trajectory.from_hdf5(tmp_path / "ref.h5")
    cols = ["t", "n_before", "n_after", "capped"]
    assert back.remesh[cols].equals(ref.remesh[cols])
    _a_file_from_before_the_capped_record_reads_and_rewrites(tmp_path / "ref.h5", tmp_path)
    np.testing.assert_array_equal(back.D, ref.D)
    assert len(back.final.vertices) == len(ref.final.vertices) != len(v.vertices)
    with __import__("h5py").File(tmp_path / "ref.h5", "r") as h:
        assert h["shapes"].attrs["layout"] == "groups" and "00000" in h["shapes"] and "faces" in h["shapes/00001"]
    path = tmp_path / "killed.h5"
    bisolver.simulate(v, flow, output=path, max_steps=23, **kw)   # killed between remeshes, checkpoint at step 20
    part = bisolver.Trajectory.from_hdf5(path)
    assert len(part.remesh) >= 1 and len(part) < len(ref)   # it had remeshed before it was killed
    done = bisolver.simulate(v, flow, output=path, resume=True, **kw)
    np.testing.assert_array_equal(done.t, ref.t)
    np.testing.assert_array_equal(done.D, ref.D)
    assert len(done.remesh) == len(ref.remesh)
    assert done.attrs["futile_remeshes"] == ref.attrs["futile_remeshes"] >= 0   # counted across the resume
    assert back.attrs["futile_remeshes"] == ref.attrs["futile_remeshes"]       # and in the file
    _the_plot_marks_the_remeshes(back)
    _the_export_plays_the_changing_mesh(tmp_path / "ref.h5", back, tmp_path)


def _a_file_from_before_the_capped_record_reads_and_rewrites(run, tmp_path):
    """Remesh events gained ``capped``; a file without it reads as 0 (not known to be capped)
    and can be written again (``Trajectory.to_hdf5``)."""
    import shutil

    import h5py
    old = tmp_path / "before_capped.h5"
    shutil.copy(run, old)
    with h5py.File(old, "a") as h:
        del h["remesh/capped"]
    traj = bisolver.Trajectory.from_hdf5(old)
    assert len(traj.remesh) >= 1 and (traj.remesh["capped"] == 0).all()
    traj.to_hdf5(tmp_path / "rewritten.h5")
    again = bisolver.Trajectory.from_hdf5(tmp_path / "rewritten.h5")
    assert again.remesh[["t", "n_after", "capped"]].equals(traj.remesh[["t", "n_after", "capped"]])


def _the_plot_marks_the_remeshes(traj):
    """bisolver plot: one grey vertical line per remesh, at its time, in the D(t) panel."""
    from bisolver.analysis.plots import plot_trajectory
    fig = plot_trajectory(traj)
    ax = fig.axes[0]
    xs = sorted(float(line.get_xdata()[0]) for line in ax.get_lines() if line.get_color() == "0.6")
    np.testing.assert_allclose(xs, sorted(traj.remesh["t"]), rtol=0, atol=0)
    assert any(t.get_text().startswith("remesh") for t in ax.get_legend().get_texts())


def _the_export_plays_the_changing_mesh(run, traj, tmp_path):
    """bisolver export: each XDMF step carries its own vertex count and, after a remesh, its own
    triangles (read back with meshio's XDMF reader of one step's arrays)."""
    import h5py
    from bisolver.commands.cli import main
    assert main(["export", str(run), "--out", str(tmp_path / "run.xdmf"), "--no-progress"]) == 0
    xml = (tmp_path / "run.xdmf").read_text()
    with h5py.File(tmp_path / "run.xdmf.h5", "r") as h:
        sizes = [h["vertices"][k].shape[0] for k in sorted(h["vertices"])]
        assert sizes == [len(traj.shape(k).vertices) for k in range(len(traj.shape_t))]
        assert len(h["faces"]) >= 2   # new triangles written when the mesh changed
    assert xml.count("<Topology") == len(sizes)


def test_each_step_records_the_area_and_volume_change_it_left_before_the_projection():
    """The solver's own conservation error per step (docs/solver.md): nonzero (the projection has
    work to do), small at level 3 in a moderate flow (< 1e-3), of the order of the discrete
    flux of u.n times dt, on every row of an sbdf2 run (each row is the end of a step)."""
    v = bisolver.make_vesicle(nu=0.85, level=3)
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=28.8, De=6.4), t_end=0.01)
    dA, dV = traj.step_area_change, traj.step_volume_change
    assert np.all(np.isfinite(dA[1:])) and np.all(np.isfinite(dV[1:]))
    area, volume = traj.step_conservation()
    assert 1e-12 < volume < 1e-3 and 1e-12 < area < 1e-3
    a, vol = traj.drift()
    assert a < 1e-12 and vol < 1e-12   # the projection removes it


def test_curvature_fits_and_the_guard_work_at_valence_four():
    """A split makes valence-4 vertices, whose 1-ring has five points, too few for the guard's
    quadratic (six coefficients): that stencil grows instead of the fit failing (it raised
    LinAlgError in a Ca = 300 run at level 3)."""
    from bisolver.surface.mesh_quality import guarded_curvature
    v, f = bisolver.icosphere(3)
    m = _Mesh(v, f)
    for a, b in m.edges()[:200:7]:
        if len(m.edge_faces(a, b)) == 2:
            mid = 0.5 * (m.V[a] + m.V[b])
            m.split(a, b, mid / np.linalg.norm(mid))
    v2, f2 = m.compact()
    assert np.bincount(f2.reshape(-1)).min() == 4
    fit, _ = guarded_curvature(v2, f2)
    local = bisolver.surface.curvature.fitted_curvature(v2, f2, degree=2, rings=1)
    assert np.abs(fit.H - 1).max() < 0.05 and np.all(np.isfinite(local.H))


def test_a_futile_remesh_is_dropped_and_the_next_check_waits_longer(monkeypatch):
    """A remesh that keeps N and gains less than a degree of smallest angle would only restart
    the error estimate and drop the LU (the nu 0.64 tube at level 3 spent half its time in such
    remeshes): the stepper keeps its state, records no event, and doubles its wait."""
    import bisolver.dynamics.stepper as stepper_module
    from bisolver.dynamics.remeshing import MAX_REMESH_WAIT, RemeshEvent, futile, next_wait
    v = bisolver.make_vesicle(nu=0.9, level=2)
    opts = RemeshSettings(trigger_ratio=1.0001, check_every=2)     # every check asks for a remesh
    st = bisolver.Stepper(v, settings=bisolver.SolverSettings(remesh=True, remesh_options=opts))

    def no_change(s, faces, o, max_edge):
        ev = RemeshEvent(s.t, len(s.vertices), len(s.vertices), s.min_angle_deg, s.min_angle_deg + 0.5, 0.0, 0.0,
                         0, 0, 0, 0.0)
        return s, faces, ev
    monkeypatch.setattr(stepper_module, "remesh_state", no_change)
    waits = []
    for _ in range(12):
        st.step(np.zeros((3, 3)), 10.0)
        waits.append(st._state.remesh_wait)
    assert st.remesh_events == [] and st._state.un_prev is not None   # nothing recorded, the estimate kept
    assert sorted(set(waits)) == [0, 2, 4, 8]                        # 2 steps, then doubled at each futile remesh
    assert st._state.futile_angle_deg == pytest.approx(st._state.min_angle_deg, abs=1.0)   # the angle it saw, kept
    dropped = st.state.futile_remeshes
    assert dropped == 3 == sum(b > a for a, b in zip(waits, waits[1:]))   # one per doubled wait: counted
    st.restore(st.checkpoint())
    assert st.state.futile_remeshes == dropped                            # and checkpointed
    assert next_wait(MAX_REMESH_WAIT, 10) == MAX_REMESH_WAIT
    assert futile(RemeshEvent(0, 10, 10, 20.0, 20.9, 0, 0, 0, 0, 0, 0.0))
    assert not futile(RemeshEvent(0, 10, 11, 20.0, 20.0, 0, 0, 0, 0, 0, 0.0))
    assert not futile(RemeshEvent(0, 10, 10, 20.0, 22.0, 0, 0, 0, 0, 0, 0.0))
    assert futile(RemeshEvent(0, 10, 16, 19.5, 11.95, 0, 0, 0, 0, 0, 0.0))    # ended below both 19.5 and 15 deg
    assert not futile(RemeshEvent(0, 10, 16, 19.5, 16.0, 0, 0, 0, 0, 0, 0.0))  # worse, but above 15 deg
    assert not futile(RemeshEvent(0, 10, 16, 12.0, 13.0, 0, 0, 0, 0, 0, 0.0))  # below 15 deg, but better


def test_an_angle_below_the_floor_remeshes_at_once_however_fresh_the_mesh():
    """The wait after a remesh (check_every steps) is for the resolution and the 20 deg trigger;
    an angle under floor_min_angle_deg remeshes at the next step, unless the last remesh was
    futile (then it waits check_every, as long as the mesh has not worn further since), so that a
    collapsing tip cannot shear the mesh far below the floor between two checks."""
    from dataclasses import replace

    from bisolver.dynamics.remeshing import needs_remesh
    v = bisolver.make_vesicle(nu=0.9, level=2)
    opts = RemeshSettings(check_every=10)
    base = StepperState(t=0.0, vertices=v.vertices, dt=1e-3, area0=v.area, volume0=v.volume, steps=3)
    for angle, wait, since, expect in [(16.0, 0, 1, True),      # under the floor: at once
                                       (18.0, 0, 1, False),     # under the trigger only: after the wait
                                       (18.0, 0, 10, True),
                                       (16.0, 20, 1, False),    # after a futile remesh: check_every
                                       (16.0, 20, 10, True),
                                       (16.0, 0, 0, False)]:    # not on the step of the remesh itself
        s = replace(base, min_angle_deg=angle, remesh_wait=wait)
        assert needs_remesh(s, v.faces, opts, 1.0, since) is expect, (angle, wait, since)
    # the futile remesh saw 16 deg: worn by more than FUTILE_ANGLE_GAIN_DEG since, the floor acts at once again
    # (the Ca 300 flip from level 3's own equilibrium went from 10.9 deg to 2.04 deg under the back-off)
    for angle, expect in [(15.5, False), (14.0, True), (3.0, True)]:
        s = replace(base, min_angle_deg=angle, remesh_wait=20, futile_angle_deg=16.0)
        assert needs_remesh(s, v.faces, opts, 1.0, 1) is expect, angle
    with pytest.raises(ValueError, match="floor_min_angle_deg"):
        RemeshSettings(floor_min_angle_deg=25.0)


def test_every_row_records_the_smallest_angle_of_its_mesh(tmp_path):
    v = bisolver.make_vesicle(nu=0.9, level=2)
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=5.0, De=1.0), t_end=0.02, output=tmp_path / "r.h5")
    assert np.all(np.isfinite(traj.min_angle_deg)) and len(traj.min_angle_deg) == len(traj)
    assert traj.min_angle_deg[0] == pytest.approx(min_angle_deg(v.vertices, v.faces))
    assert traj.min_angle_deg.min() == pytest.approx(traj.attrs["min_angle_deg"], abs=1e-9)
    back = bisolver.Trajectory.from_hdf5(tmp_path / "r.h5")
    np.testing.assert_array_equal(back.min_angle_deg, traj.min_angle_deg)


def test_a_remesh_never_ends_below_both_its_input_and_15_degrees():
    """The remesh's contract for the stepper: its smallest angle is at least min(the input's,
    15 deg) - by a second pass, the repair of the input, or the input itself (then futile)."""
    rng = np.random.default_rng(1)
    v, f = bisolver.icosphere(2)
    for axes, noise in (((2.5, 0.5, 0.5), 0.0), ((1.0, 1.0, 1.0), 0.02), ((3.0, 1.0, 0.4), 0.01)):
        x = v * np.array(axes) + rng.normal(0.0, noise, v.shape)
        r = remesh(x, f)
        _valid(r.vertices, r.faces)
        assert r.min_angle_after_deg >= min(r.min_angle_before_deg, 15.0) - 1e-9, (axes, r)
        assert r.min_angle_after_deg == pytest.approx(min_angle_deg(r.vertices, r.faces))


def test_a_size_field_far_finer_than_the_mesh_is_met_with_fewer_passes():
    """A Ca 1000 flip (nu 0.8, De 1, t = 1.519; the step-ceiling and angle-guard recipe of
    docs/solver.md): wrinkles at both tips ask for edges of 0.02 where the mesh's are 0.15. The
    three passes refine the first pass's slivers (2927 vertices, 0.61 deg; the second try 1.3
    deg, the repair 7.3: all below the input's 15.65, so the remesh used to return the input
    and the run wore to 13.2 deg under futile remeshes). One pass meets it part way with a
    better mesh (1583 vertices, 16.3 deg), from which the next remesh goes on (21.1 deg)."""
    from pathlib import Path
    d = np.load(Path(__file__).parent / "data" / "ca1000_flip_wrinkles.npz")
    v, f = d["vertices"], d["faces"].astype(np.int64)
    r = remesh(v, f, RemeshSettings(), float(d["max_edge"]), float(d["t"]))
    _valid(r.vertices, r.faces)
    assert r.min_angle_before_deg == pytest.approx(15.65, abs=0.01)
    assert len(r.vertices) > 1.5 * len(v) and r.min_angle_after_deg > r.min_angle_before_deg + 0.5, r
    assert r.min_angle_after_deg == pytest.approx(min_angle_deg(r.vertices, r.faces))


def test_the_size_field_is_checked_every_resolution_every_steps():
    """resolution_every = 1: the edges are judged against the size field on every step from the
    second after a remesh (a Ca 300 flip outgrew the mesh between checks every 10 steps,
    docs/solver.md); by default it follows check_every (10): on multiples of 10 steps, from the
    tenth after a remesh; a futile remesh's back-off delays both."""
    from dataclasses import replace

    from bisolver.dynamics.remeshing import needs_remesh
    v = bisolver.make_vesicle(nu=0.9, level=2)
    base = StepperState(t=0.0, vertices=v.vertices, dt=1e-3, area0=v.area, volume0=v.volume, steps=13,
                        min_angle_deg=40.0)
    every = RemeshSettings(trigger_ratio=1.0001, resolution_every=1)   # any mesh is off this size field
    assert not needs_remesh(base, v.faces, every, 1.0, 1)
    assert needs_remesh(base, v.faces, every, 1.0, 2)
    assert not needs_remesh(replace(base, remesh_wait=8), v.faces, every, 1.0, 9)
    assert needs_remesh(replace(base, remesh_wait=8), v.faces, every, 1.0, 10)
    sparse = RemeshSettings(trigger_ratio=1.0001)
    assert not needs_remesh(base, v.faces, sparse, 1.0, 12)                      # step 13: not a multiple of 10
    assert needs_remesh(replace(base, steps=20), v.faces, sparse, 1.0, 12)
    assert not needs_remesh(replace(base, steps=20), v.faces, sparse, 1.0, 9)    # too fresh
    assert not needs_remesh(base, v.faces, RemeshSettings(), 1.0, 5)            # a mesh on its size field
    with pytest.raises(ValueError, match="resolution_every"):
        RemeshSettings(resolution_every=0)


def test_the_remeshers_cross_product_is_numpys_bit_for_bit():
    """``_cross3`` replaced np.cross in the remesher's edits for speed; the remesh must not change."""
    from bisolver.surface.remesh import _cross3
    rng = np.random.default_rng(0)
    for _ in range(2000):
        u = rng.standard_normal(3) * 10.0 ** rng.uniform(-6, 3)
        v = rng.standard_normal(3) * 10.0 ** rng.uniform(-6, 3)
        assert np.array_equal(_cross3(u, v), np.cross(u, v))


def test_a_mesh_the_vertex_cap_holds_short_is_judged_from_where_the_remesh_left_it():
    """A remesh that max_vertices stops short of the size field says so (``capped``), and the
    resolution trigger then measures from the mesh it left (``size_field_slack``): otherwise that
    mesh is off its size field at once, and a lambda 10 compression at the cap was remeshed every
    second step (docs/solver.md, "Remeshing"). The trigger turns True again once the size field
    asks trigger_ratio more than the cap allowed, and the too-fine side is not eased."""
    from bisolver.dynamics.remeshing import off_size_field, size_field_slack
    ves = bisolver.make_vesicle(nu=0.85, level=3)
    v, f = ves.vertices * np.array([1.6, 0.8, 0.8]), ves.faces
    A0, V0 = total_area(v, f), enclosed_volume(v, f)
    L0 = mean_edge_length(v, f)
    fine = RemeshSettings(curvature_fraction=0.2, max_vertices=900)
    assert not remesh(v, f, RemeshSettings(curvature_fraction=0.2)).capped   # (1815 vertices: the cap 8000 not reached)
    s = StepperState(t=0.5, vertices=v, dt=1e-3, area0=A0, volume0=V0, faces=f)
    new, f2, event = remesh_state(s, f, fine, L0)
    assert len(new.vertices) <= 900 and new.resolution_slack > 1.0
    assert event.capped == 1                                                # and the record says so
    x = new.vertices
    assert new.resolution_slack == size_field_slack(x, f2, fine, L0)
    assert off_size_field(x, f2, fine, L0)                                  # short of the field: always off
    assert not off_size_field(x, f2, fine, L0, new.resolution_slack)        # judged from where it was left
    finer = RemeshSettings(curvature_fraction=0.2 / 1.8, min_edge=0.002, max_vertices=900)
    assert off_size_field(x, f2, finer, L0, new.resolution_slack)          # the field moved 1.8x further
    coarse = RemeshSettings(curvature_fraction=0.35 * 4, max_vertices=900)
    assert off_size_field(x, f2, coarse, 4 * L0, new.resolution_slack)     # far too fine: not eased
    # an uncapped remesh sets no slack, and the slack is checkpointed
    met, _, met_event = remesh_state(s, f, RemeshSettings(curvature_fraction=0.25), L0)
    assert met.resolution_slack == 1.0 and met_event.capped == 0
    assert StepperState.from_checkpoint(new.checkpoint()).resolution_slack == new.resolution_slack
