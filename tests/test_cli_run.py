"""``bisolver run``: a short run writes the contract's HDF5 layout and a one-line summary;
--resume continues; bad parameters exit 2 with a message naming the parameter."""
import json

import h5py
import numpy as np
import pytest

from bisolver.commands.cli import main


def test_run_writes_contract_layout_and_summary(tmp_path, capsys):
    out = tmp_path / "run.h5"
    rc = main(["run", "--nu", "0.95", "--ca", "2", "--de", "1", "--cycles", "0.02", "--level", "2",
               "--out", str(out), "--no-progress"])
    assert rc == 0
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert line.startswith("bisolver run:") and "area drift" in line and str(out) in line
    with h5py.File(out, "r") as h:
        n = len(h["t"])
        for k in ("t", "D", "lx", "ly", "lz", "area", "volume", "Ca_x", "N1", "N2"):
            assert h[k].shape == (n,)
        assert h["S"].shape == (n, 3, 3)
        assert h["shapes/vertices"].shape[1:] == (162, 3) and h["shapes/faces"].shape == (320, 3)
        for k in ("nu", "Ca", "De", "lam", "level", "solver_scheme", "solver_tol", "package_version"):
            assert k in h.attrs
        assert h.attrs["level"] == 2 and abs(h["t"][-1] - 0.02) < 1e-12
        assert np.all(np.diff(h["t"][:]) > 0)
    # resuming a finished run keeps it as it is
    rc = main(["run", "--nu", "0.95", "--ca", "2", "--de", "1", "--cycles", "0.02", "--level", "2",
               "--out", str(out), "--no-progress", "--resume"])
    assert rc == 0
    with h5py.File(out, "r") as h:
        assert len(h["t"]) == n


def test_fit_ridge_reaches_the_solver(tmp_path, capsys):
    out = tmp_path / "ridge.h5"
    rc = main(["run", "--nu", "0.9", "--ca", "2", "--cycles", "0.005", "--level", "2", "--scheme", "semi-implicit",
               "--fit-ridge", "1e-3", "--out", str(out), "--no-progress"])
    assert rc == 0
    with h5py.File(out, "r") as h:
        assert h.attrs["solver_fit_ridge"] == pytest.approx(1e-3) and h.attrs["solver_scheme"] == "semi-implicit"


def test_conservation_tol_reaches_the_solver(tmp_path, capsys):
    out = tmp_path / "bound.h5"
    rc = main(["run", "--nu", "0.9", "--ca", "2", "--cycles", "0.005", "--level", "2",
               "--conservation-tol", "1e-4", "--step-ceiling", "0.9", "--order-drop-after", "2", "--out", str(out),
               "--no-progress"])
    assert rc == 0
    with h5py.File(out, "r") as h:
        assert h.attrs["solver_conservation_tol"] == pytest.approx(1e-4)
        assert h.attrs["solver_step_ceiling"] == pytest.approx(0.9)
        assert h.attrs["solver_order_drop_after"] == 2
        assert np.nanmax(np.abs(h["step_area_change"][:])) <= 1e-4
        assert h.attrs["rejected_conservation_steps"] + h.attrs["rejected_error_steps"] + \
            h.attrs["rejected_mesh_steps"] == h.attrs["rejected_steps"]


@pytest.mark.parametrize("args, name", [
    (["--nu", "1.2"], "--nu"), (["--ca", "-1"], "--ca"), (["--de", "0"], "--de"),
    (["--lam", "-2"], "--lam"), (["--level", "7"], "--level"), (["--cycles", "0"], "--cycles"),
    (["--dt=-1e-3"], "--dt"), (["--tol", "0"], "--tol"), (["--fit-ridge", "2"], "--fit-ridge"),
    (["--conservation-tol", "0"], "--conservation-tol"), (["--step-ceiling", "1.5"], "--step-ceiling"),
    (["--step-ceiling", "0"], "--step-ceiling"), (["--order-drop-after", "0"], "--order-drop-after"),
    (["--remesh", "--resolution-every", "0"], "--resolution-every"),
    (["--resolution-every", "1"], "--resolution-every"), (["--remesh", "--angle-guard", "70"], "--angle-guard"),
    (["--angle-guard", "15"], "--angle-guard"), (["--min-edge", "0.04"], "--min-edge"),
    (["--remesh", "--min-edge", "0"], "--min-edge"), (["--remesh", "--max-vertices", "3"], "--max-vertices"),
    (["--strong-flow", "--droplet"], "--strong-flow"), (["--strong-flow", "--min-edge", "2"], "--min-edge")])
def test_bad_parameters_exit_2(tmp_path, capsys, args, name):
    rc = main(["run", "--out", str(tmp_path / "x.h5"), "--no-progress"] + args)
    assert rc == 2
    assert name in capsys.readouterr().err


def test_resume_of_missing_file_is_an_error(tmp_path, capsys):
    rc = main(["run", "--out", str(tmp_path / "none.h5"), "--resume", "--no-progress"])
    assert rc == 2 and "--resume" in capsys.readouterr().err


def test_run_that_cannot_continue_exits_3(tmp_path, capsys, monkeypatch):
    """A SimulationError from the solver becomes exit code 3 with its time, dt and reason."""
    import bisolver

    def broken(*args, **kwargs):
        raise bisolver.SimulationError(0.25, 1e-9, "local error too large at dt_min")

    monkeypatch.setattr(bisolver, "simulate", broken)
    rc = main(["run", "--nu", "0.95", "--level", "2", "--out", str(tmp_path / "x.h5"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 3 and "t = 0.25" in err and "dt_min" in err


def test_resolution_every_and_angle_guard_reach_the_remesher(tmp_path, capsys):
    out = tmp_path / "r.h5"
    rc = main(["run", "--nu", "0.9", "--ca", "2", "--cycles", "0.002", "--level", "2", "--remesh",
               "--resolution-every", "1", "--angle-guard", "15", "--out", str(out), "--no-progress"])
    assert rc == 0
    assert "more dropped as futile" in capsys.readouterr().out
    with h5py.File(out, "r") as h:
        options = json.loads(h.attrs["solver_remesh_options"])
        assert options["resolution_every"] == 1 and options["step_angle_guard_deg"] == 15.0


def test_strong_flow_sets_the_recipe_and_each_flag_given_replaces_its_part(tmp_path, capsys):
    """--strong-flow is SolverSettings.strong_flow() (remeshed, tol 1e-3 and the safeguards); a flag
    given beside it wins, and the file records what ran."""
    from bisolver import SolverSettings
    recipe = SolverSettings.strong_flow()
    out = tmp_path / "strong.h5"
    rc = main(["run", "--nu", "0.9", "--ca", "2", "--cycles", "0.002", "--level", "2", "--strong-flow",
               "--max-vertices", "900", "--step-ceiling", "0.8", "--out", str(out), "--no-progress"])
    assert rc == 0 and "held short of the size field by --max-vertices" in capsys.readouterr().out
    with h5py.File(out, "r") as h:
        a = h.attrs
        assert a["solver_remesh"] and a["solver_tol"] == pytest.approx(recipe.tol) == pytest.approx(1e-3)
        assert a["solver_conservation_tol"] == pytest.approx(recipe.conservation_tol)
        assert a["solver_order_drop_after"] == recipe.order_drop_after
        assert a["solver_step_ceiling"] == pytest.approx(0.8)
        options = json.loads(a["solver_remesh_options"])
        assert options["max_vertices"] == 900
        for name in ("resolution_every", "step_angle_guard_deg", "min_edge"):
            assert options[name] == getattr(recipe.remesh_options, name), name
    # the same command resumes (the run is finished: it stays as it is)
    rc = main(["run", "--nu", "0.9", "--ca", "2", "--cycles", "0.002", "--level", "2", "--strong-flow",
               "--max-vertices", "900", "--step-ceiling", "0.8", "--out", str(out), "--no-progress", "--resume"])
    assert rc == 0
