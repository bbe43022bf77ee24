"""Area-difference elasticity (bisolver.surface.ade): energy, force, equilibria, dynamics.

Equilibria are checked against the independent axisymmetric minimiser (tests/axisym_reference.py,
which knows nothing of meshes), the force against finite differences of the energy.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import axisym_reference as ref  # noqa: E402

import bisolver  # noqa: E402
from bisolver.dynamics.flows import NoFlow  # noqa: E402
from bisolver.surface.ade import ADE, ade_energy_and_gradient, ade_traction, reduced_area_difference  # noqa: E402
from bisolver.surface.curvature import fitted_curvature, vertex_area_weights  # noqa: E402
from bisolver.surface.equilibrium import relax  # noqa: E402
from bisolver.surface.geometry import total_area  # noqa: E402

# nu 0.8 oblate with alpha 30, delta_a0 1: ADE thickens the biconcave disc from 0.893 to 0.931
# (reference), a shape change the energies and the dynamics can see.
OBLATE = (0.8, "oblate", (30.0, 1.0))


def _thickness(x: np.ndarray) -> float:
    return float(x[:, 2].max() - x[:, 2].min())


@pytest.mark.parametrize("kw, name", [(dict(alpha=-1.0, delta_a0=1.0), "alpha"),
                                      (dict(alpha=np.nan, delta_a0=1.0), "alpha"),
                                      (dict(alpha=True, delta_a0=1.0), "alpha"),
                                      (dict(alpha=1.0, delta_a0="1"), "delta_a0"),
                                      (dict(alpha=1.0, delta_a0=np.inf), "delta_a0")])
def test_bad_parameters_are_named(kw, name):
    with pytest.raises(ValueError, match=name):
        ADE(**kw)


def test_make_vesicle_refuses_a_non_ade():
    with pytest.raises(TypeError, match="ade"):
        bisolver.make_vesicle(0.9, level=1, relax=False, ade=(1.0, 1.0))


def test_area_difference_of_sphere_prolate_oblate_and_scale_invariance():
    s4 = bisolver.make_vesicle(1.0, level=4, shape="sphere")
    assert abs(s4.area_difference() - 1.0) < 1e-3
    p = bisolver.make_vesicle(0.9, level=3, relax=False)
    o = bisolver.make_vesicle(0.9, level=3, shape="oblate", relax=False)
    assert p.area_difference() > o.area_difference() > 1.0
    assert np.isclose(reduced_area_difference(3.0 * p.vertices, p.faces), p.area_difference(), rtol=1e-12)
    ade = ADE(2.0, 1.1)
    assert np.isclose(ade_energy_and_gradient(3.0 * p.vertices, p.faces, ade)[0],
                      ade.energy(p.area_difference()), rtol=1e-12)
    assert np.isclose(ade.energy(1.0), 8 * np.pi ** 2 * 2.0 * 0.01)


def test_discrete_gradient_is_exact():
    v = bisolver.make_vesicle(0.85, level=2, relax=False)
    ade = ADE(4.0, 1.2)
    W, g = ade_energy_and_gradient(v.vertices, v.faces, ade)
    d = np.random.default_rng(3).normal(size=v.vertices.shape)
    h = 1e-6
    fd = (ade_energy_and_gradient(v.vertices + h * d, v.faces, ade)[0]
          - ade_energy_and_gradient(v.vertices - h * d, v.faces, ade)[0]) / (2 * h)
    assert abs(np.sum(g * d) - fd) < 1e-6 * abs(fd)


def test_fitted_traction_is_the_first_variation_of_the_energy():
    """int [[f]]_ADE . n psi dA against dW_ADE / d eps along x + eps psi n: O(h^2)."""
    ade = ADE(30.0, 1.0)
    rel = []
    for level in (3, 4):
        v = bisolver.make_vesicle(0.8, level=level, shape="oblate", relax=False)
        x, f = v.vertices, v.faces
        fit = fitted_curvature(x, f)
        psi = 1.0 + x[:, 0] ** 2 - 0.5 * x[:, 2] + x[:, 1] * x[:, 2]
        tr = ade_traction(fit.H, fit.K, fit.normals, reduced_area_difference(x, f), total_area(x, f), ade)
        weak = np.sum(np.einsum("ij,ij->i", tr, fit.normals) * psi * vertex_area_weights(x, f))
        h, dx = 1e-5, psi[:, None] * fit.normals
        fd = (ade.energy(reduced_area_difference(x + h * dx, f)) - ade.energy(reduced_area_difference(x - h * dx, f))) / (2 * h)
        rel.append(abs(weak / fd - 1.0))
    assert rel[0] < 0.1 and rel[1] < 0.02 and rel[1] < rel[0] / 3


def test_reference_ade_minimum_is_stationary_and_below_helfrich_shape():
    """The reference's ADE minimum has lower total energy than the Helfrich shape of the branch
    and moves the area difference toward delta_a0."""
    nu, shape, ade = OBLATE
    bc, r = ref.equilibrium(nu, shape), ref.equilibrium(nu, shape, ade=ade)
    assert r.success
    p_bc = np.array(ref._branch_point(nu, shape, ref.N_MODES)[0])
    assert r.energy < ref.total_energy(p_bc, ade) - 1e-3
    assert abs(r.area_difference - ade[1]) < abs(bc.area_difference - ade[1])
    assert r.lengths()[2] > bc.lengths()[2] + 0.03          # the disc thickens


def _relaxed(nu, shape, ade, level):
    v0 = bisolver.make_vesicle(nu, level=level, shape=shape, relax=False, ade=ADE(*ade))
    return relax(v0, return_report=True)


def test_relaxed_ade_oblate_matches_reference_level3():
    nu, shape, ade = OBLATE
    v, rep = _relaxed(nu, shape, ade, 3)
    r = ref.equilibrium(nu, shape, ade=ade)
    assert rep.converged and v.ade == ADE(*ade)
    assert abs(rep.energy / r.energy - 1.0) < 5e-3
    assert np.isclose(v.energy(), rep.energy, rtol=1e-12)
    assert abs(rep.area_difference - r.area_difference) < 2e-3
    assert np.abs(np.array(v.lengths()) - np.array(r.lengths())).max() < 0.03
    assert rep.area_rel_error < 1e-6 and rep.volume_rel_error < 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("nu, shape, ade", [OBLATE, (0.9, "prolate", (4.0, 0.96)), (0.9, "oblate", (4.0, 0.96)),
                                            (0.9, "prolate", (4.0, 1.04)), (0.9, "oblate", (4.0, 1.04))])
def test_relaxed_ade_level4_within_half_percent(nu, shape, ade):
    v, rep = _relaxed(nu, shape, ade, 4)
    r = ref.equilibrium(nu, shape, ade=ade)
    print(f"{shape} nu={nu} ade={ade}: W/8pi {rep.reduced_energy:.5f} ref {r.reduced_energy:.5f} "
          f"rel {(rep.energy - r.energy) / r.energy:+.2e}; Da {rep.area_difference:.5f} ref {r.area_difference:.5f}")
    assert rep.converged
    assert abs(rep.energy / r.energy - 1.0) < 5e-3
    assert np.abs(np.array(v.lengths()) - np.array(r.lengths())).max() < 0.02


@pytest.mark.parametrize("level", [3, pytest.param(4, marks=pytest.mark.slow)])
def test_ade_changes_the_lowest_shape_class(level):
    """nu 0.9, alpha 4: prolate below oblate at delta_a0 1.04 (as without ADE), oblate below
    prolate at 0.96, in the reference and on the mesh."""
    for da0, lower in ((1.04, "prolate"), (0.96, "oblate")):
        ref_e = {s: ref.equilibrium(0.9, s, ade=(4.0, da0)).energy for s in ("prolate", "oblate")}
        mesh_e = {s: _relaxed(0.9, s, (4.0, da0), level)[1].energy for s in ("prolate", "oblate")}
        for e in (ref_e, mesh_e):
            assert min(e, key=e.get) == lower


def test_the_tube_prefers_the_oblate_only_below_a_crossover_delta_a0():
    """nu 0.64, alpha 4 (the paper's tube; docs/ade.md, "How far delta_a0 must fall"): the
    relaxed ADE branches of the reference cross where the Helfrich shapes, frozen, predict,
    W_p + 8 pi^2 alpha (Da_p - x)^2 = W_o + 8 pi^2 alpha (Da_o - x)^2 (the shapes' Delta a hardly
    move under ADE), about 10 % below the tube's own Delta a. (The mesh's relaxation is not
    compared: on a fixed level-3 mesh the tube's ADE descent at these delta_a0 ends either held
    by the smoothing or in a degenerate mesh, docs/ade.md.)"""
    nu, alpha = 0.64, 4.0
    pro, obl = ref.equilibrium(nu, "prolate"), ref.equilibrium(nu, "oblate")
    assert obl.energy < pro.energy                          # without ADE the tube is the metastable branch
    c = 8 * np.pi ** 2 * alpha
    dp, do = pro.area_difference, obl.area_difference
    frozen = ((pro.energy - obl.energy) / c + dp ** 2 - do ** 2) / (2 * (dp - do))

    def gap(x):
        return ref.equilibrium(nu, "prolate", ade=(alpha, x)).energy - ref.equilibrium(nu, "oblate", ade=(alpha, x)).energy

    assert gap(frozen - 0.01) > 0 > gap(frozen + 0.01)   # the relaxed crossover is within 0.01 of the frozen one
    assert 0.12 < dp - frozen < 0.16


def test_a_relaxation_held_above_its_lowest_energy_by_the_smoothing_is_not_reported_converged():
    """The tube with ADE alpha 4 and delta_a0 1.15 (docs/ade.md, "Relaxing with a strong ADE
    term"): the smoothing sweeps drag W back up until the stagnation test stops, above the
    start's W; the report must not call that converged."""
    tube = bisolver.make_vesicle(0.64, level=3, shape="prolate", relax=True, relax_level=4)
    v, rep = relax(bisolver.Vesicle(tube.vertices, tube.faces, ADE(4.0, 1.15)), return_report=True)
    assert rep.energy > min(rep.history) * (1 + 1e-3)
    assert not rep.converged


def test_ade_equilibrium_stays_at_rest_in_the_dynamics():
    """Without flow the ADE-relaxed disc keeps its thickness with ADE in the traction and
    thins toward the Helfrich disc (0.893) without it."""
    nu, shape, ade = OBLATE
    v = bisolver.make_vesicle(nu, level=3, shape=shape, ade=ADE(*ade))
    r = ref.equilibrium(nu, shape, ade=ade)
    with_ade = bisolver.simulate(v, NoFlow(), t_end=1.0)
    without = bisolver.simulate(bisolver.Vesicle(v.vertices, v.faces), NoFlow(), t_end=1.0)
    h0, h_ade, h_bc = _thickness(v.vertices), _thickness(with_ade.final_vertices), _thickness(without.final_vertices)
    assert abs(h_ade - h0) < 0.01 and abs(h_ade - r.lengths()[2]) < 0.015
    assert h_bc < h0 - 0.03


def test_run_file_records_ade_and_resume_refuses_another(tmp_path):
    v = bisolver.make_vesicle(0.9, level=2, ade=ADE(2.0, 1.05))
    out = tmp_path / "run.h5"
    flow = bisolver.LAOE(Ca=2.0, De=1.0)
    bisolver.simulate(v, flow, t_end=0.2, output=out, max_steps=3)
    import h5py
    with h5py.File(out, "r") as h:
        assert h.attrs["ade_alpha"] == 2.0 and h.attrs["ade_delta_a0"] == 1.05
    with pytest.raises(ValueError, match="ade_alpha"):
        bisolver.simulate(bisolver.Vesicle(v.vertices, v.faces, ADE(3.0, 1.05)), flow, t_end=0.2, output=out, resume=True)
    with pytest.raises(ValueError, match="ade_alpha"):
        bisolver.simulate(bisolver.Vesicle(v.vertices, v.faces), flow, t_end=0.2, output=out, resume=True)
    tr = bisolver.simulate(v, flow, t_end=0.2, output=out, resume=True)
    assert tr.t[-1] == pytest.approx(0.2)
    assert bisolver.Trajectory.from_hdf5(out).final.ade == ADE(2.0, 1.05) and tr.shape(0).ade == ADE(2.0, 1.05)
    assert bisolver.refine_vesicle(v).ade == ADE(2.0, 1.05)


def test_cli_run_with_ade_records_it_and_resumes(tmp_path, capsys):
    from bisolver.commands.cli import main
    import h5py
    out = tmp_path / "ade.h5"
    base = ["run", "--nu", "0.9", "--ca", "2", "--cycles", "0.01", "--level", "2", "--out", str(out), "--no-progress"]
    assert main(base + ["--ade-alpha", "2"]) == 0
    assert "ADE alpha 2" in capsys.readouterr().out
    with h5py.File(out, "r") as h:
        v0 = bisolver.Vesicle(h["shapes/vertices"][0], h["shapes/faces"][:])
        assert h.attrs["ade_alpha"] == 2.0
        assert h.attrs["ade_delta_a0"] == pytest.approx(v0.area_difference(), rel=1e-12)   # ADE-neutral start
    assert main(base + ["--ade-alpha", "2", "--resume"]) == 0
    assert main(base + ["--ade-alpha", "3", "--resume"]) == 2
    assert "ade_alpha" in capsys.readouterr().err


@pytest.mark.parametrize("extra, name", [(["--ade-alpha", "-1"], "--ade-alpha"),
                                         (["--ade-alpha", "nan"], "--ade-alpha"),
                                         (["--ade-delta-a0", "1.1"], "--ade-delta-a0"),
                                         (["--ade-alpha", "1", "--ade-delta-a0", "0"], "--ade-delta-a0"),
                                         (["--ade-alpha", "1", "--droplet"], "--ade-alpha")])
def test_cli_refuses_bad_ade_options(tmp_path, capsys, extra, name):
    from bisolver.commands.cli import main
    out = tmp_path / "bad.h5"
    assert main(["run", "--level", "1", "--cycles", "0.01", "--out", str(out), "--no-progress"] + extra) == 2
    assert name in capsys.readouterr().err and not out.exists()
