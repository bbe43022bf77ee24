"""Files and bad input of the bisolver side (issue 20): a second writer, resume checks, grids,
step sizes, output paths, interruptions. Each of these did harm or gave a traceback before."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

import bisolver
from bisolver.commands.cli import main
from bisolver.dynamics.trajectory import Trajectory, TrajectoryWriter
from bisolver.files import FileBusyError, WriteLock, atomic_write

RUN = ["run", "--nu", "0.9", "--ca", "5", "--de", "2", "--level", "2", "--no-progress"]


def _short_run(path: Path, cycles: float = 0.1) -> None:
    assert main(RUN + ["--cycles", str(cycles), "--out", str(path)]) == 0


def _rows(path: Path) -> int:
    with h5py.File(path, "r") as h:
        return int(h.attrs["n_rows"])


def test_a_second_writer_is_refused_and_the_first_file_survives(tmp_path):
    """Defect 1: h5py's "w" truncated the file of a run still writing it."""
    path = tmp_path / "run.h5"
    with TrajectoryWriter(path, {"nu": 0.9}, bisolver.icosphere(1)[1]) as w:
        v = bisolver.icosphere(1)[0]
        for k in range(3):
            w.append(float(k), vertices=v)
        out = subprocess.run([sys.executable, "-m", "bisolver.commands.cli"] + RUN
                             + ["--cycles", "0.01", "--out", str(path), "--overwrite"], capture_output=True, text=True)
        assert out.returncode == 2
        assert "being written by another process" in out.stderr and str(os.getpid()) in out.stderr
        assert "Traceback" not in out.stderr
        w.append(3.0, vertices=v)
    assert len(Trajectory.from_hdf5(path)) == 4


def test_a_file_open_in_another_hdf5_program_is_not_truncated(tmp_path):
    path = tmp_path / "held.h5"
    with h5py.File(path, "w") as h:
        h["x"] = np.arange(5)
    holder = subprocess.Popen([sys.executable, "-c", f"import h5py, time\nh = h5py.File({str(path)!r}, 'r+')\n"
                               "print('open', flush=True)\ntime.sleep(30)"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "open"
        with pytest.raises(FileBusyError, match="open in another program"):
            TrajectoryWriter(path, {}, None, mode="w")
    finally:
        holder.kill()
        holder.wait()
    with h5py.File(path, "r") as h:
        assert list(h["x"][:]) == [0, 1, 2, 3, 4]


def test_write_lock_names_the_holder_and_is_released(tmp_path):
    target = tmp_path / "f.h5"
    with WriteLock(target):
        assert (tmp_path / "f.h5.lock").read_text() == str(os.getpid())
        code = (f"from bisolver.files import WriteLock, FileBusyError\ntry:\n    WriteLock({str(target)!r}).acquire()\n"
                "except FileBusyError as e:\n    print(e)")
        msg = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout
        assert str(os.getpid()) in msg
    assert not (tmp_path / "f.h5.lock").exists()
    WriteLock(target).acquire().release()   # free again


def test_resume_refuses_other_physics_naming_the_parameter(tmp_path, capsys):
    """Defect 2: other Ca/De/lam/nu were spliced into the old run under its stale attributes."""
    path = tmp_path / "run.h5"
    v = bisolver.make_vesicle(nu=0.9, level=2)
    bisolver.simulate(v, bisolver.LAOE(Ca=5.0, De=2.0), t_end=0.05, output=path, max_steps=3)
    n = _rows(path)
    for extra, name in ((["--ca", "7"], "Ca"), (["--de", "3"], "De"), (["--lam", "2"], "lam"),
                        (["--nu", "0.8"], "nu"), (["--level", "3"], "level"), (["--scheme", "semi-implicit"], "scheme"),
                        (["--tol", "1e-3"], "tol")):
        argv = ["run", "--nu", "0.9", "--ca", "5", "--de", "2", "--level", "2", "--cycles", "0.1", "--no-progress",
                "--out", str(path), "--resume"]
        for k in range(0, len(extra), 2):
            i = argv.index(extra[k]) if extra[k] in argv else None
            if i is None:
                argv += extra[k:k + 2]
            else:
                argv[i + 1] = extra[k + 1]
        assert main(argv) == 2, extra
        err = capsys.readouterr().err
        assert name in err and "differs from the run" in err, err
        assert _rows(path) == n   # the file is as it was
    with pytest.raises(ValueError, match="lam"):
        bisolver.simulate(v, bisolver.LAOE(Ca=5.0, De=2.0), lam=3.0, t_end=0.05, output=path, resume=True)


def _as_if_written_before(path: Path, setting: str, remesh_field: str) -> None:
    """Make the file look written before ``SolverSettings.<setting>`` and
    ``RemeshSettings.<remesh_field>`` existed: the attribute gone, the field out of the JSON."""
    import json
    with h5py.File(path, "a") as h:
        del h.attrs[f"solver_{setting}"]
        opts = json.loads(h.attrs["solver_remesh_options"])
        del opts[remesh_field]
        h.attrs["solver_remesh_options"] = json.dumps(opts, sort_keys=True)


def test_a_file_from_before_a_new_setting_resumes_at_its_default(tmp_path):
    """Adding a setting made every older file unresumable ("solver_conservation_tol differs").
    New settings default to the old behaviour, so a file that predates one continues when the
    run keeps it at its default, to the uninterrupted run's result; a run that sets it is
    refused, and the message says the file predates it."""
    v = bisolver.make_vesicle(nu=0.9, level=2)
    flow, settings = bisolver.LAOE(Ca=5.0, De=2.0), bisolver.SolverSettings(remesh=True)
    whole, part = tmp_path / "whole.h5", tmp_path / "part.h5"
    ref = bisolver.simulate(v, flow, t_end=0.2, settings=settings, output=whole)
    bisolver.simulate(v, flow, t_end=0.2, settings=settings, output=part, max_steps=30)
    _as_if_written_before(part, "conservation_tol", "resolution_every")
    with pytest.raises(ValueError, match="solver_conservation_tol = 0.0001 differs.*predates it.*'None'"):
        bisolver.simulate(v, flow, t_end=0.2, output=part, resume=True,
                          settings=bisolver.SolverSettings(remesh=True, conservation_tol=1e-4))
    resumed = bisolver.simulate(v, flow, t_end=0.2, settings=settings, output=part, resume=True)
    assert len(resumed.t) == len(ref.t) > 30
    np.testing.assert_array_equal(resumed.D, ref.D)


def test_resuming_a_finished_remeshed_run_returns_its_final_shape(tmp_path):
    """Resuming a finished run adds no row; the returned trajectory must still carry the final
    shape (``bisolver run --remesh --resume`` of a finished file printed its vertex count from it,
    and failed with "empty trajectory has no final shape")."""
    v = bisolver.make_vesicle(nu=0.9, level=2)
    flow, settings = bisolver.LAOE(Ca=5.0, De=2.0), bisolver.SolverSettings(remesh=True)
    out = tmp_path / "done.h5"
    ref = bisolver.simulate(v, flow, t_end=0.01, settings=settings, output=out)
    again = bisolver.simulate(v, flow, t_end=0.01, settings=settings, output=out, resume=True)
    assert len(again.t) == len(ref.t)
    np.testing.assert_array_equal(again.final.vertices, ref.final.vertices)
    np.testing.assert_array_equal(again.final.faces, ref.final.faces)


def test_a_file_from_before_float32_K_resumes_with_the_double_layer_it_had(tmp_path):
    """The double layer K became float32 by default after runs had been written with it in
    float64: such a file (no solver_double_layer_dtype) is refused with the default, naming
    what it ran with, and continues with float64 to the uninterrupted run's result; the CLI,
    which has no flag for it (nor for gmres_rtol, whose default has changed too), resumes with
    the file's values."""
    v = bisolver.make_vesicle(nu=0.9, level=2)
    flow, old = bisolver.LAOE(Ca=5.0, De=2.0), bisolver.SolverSettings(double_layer_dtype="float64")
    whole, part = tmp_path / "whole.h5", tmp_path / "part.h5"
    ref = bisolver.simulate(v, flow, lam=2.0, t_end=0.3, settings=old, output=whole)
    bisolver.simulate(v, flow, lam=2.0, t_end=0.3, settings=old, output=part, max_steps=30)
    with h5py.File(part, "a") as h:
        del h.attrs["solver_double_layer_dtype"]
    with pytest.raises(ValueError, match="solver_double_layer_dtype = 'float32' differs.*predates it.*'float64'"):
        bisolver.simulate(v, flow, lam=2.0, t_end=0.3, output=part, resume=True)
    resumed = bisolver.simulate(v, flow, lam=2.0, t_end=0.3, settings=old, output=part, resume=True)
    assert len(resumed.t) == len(ref.t) > 30
    np.testing.assert_array_equal(resumed.D, ref.D)
    cli = tmp_path / "cli.h5"
    assert main(RUN + ["--lam", "2", "--cycles", "0.04", "--out", str(cli)]) == 0
    with h5py.File(cli, "a") as h:   # as written before float32 K and gmres_rtol 1e-7
        assert h.attrs["solver_double_layer_dtype"] == "float32"
        del h.attrs["solver_double_layer_dtype"]
        h.attrs["solver_gmres_rtol"] = 1e-9
    assert main(RUN + ["--lam", "2", "--cycles", "0.08", "--out", str(cli), "--resume"]) == 0


def test_resume_extends_a_run_and_keeps_t_end_true(tmp_path):
    path = tmp_path / "run.h5"
    _short_run(path, cycles=0.04)
    assert main(RUN + ["--cycles", "0.08", "--out", str(path), "--resume"]) == 0
    traj = Trajectory.from_hdf5(path)
    assert traj.attrs["t_end"] == pytest.approx(0.04) and traj.t[-1] == pytest.approx(0.04)
    assert main(RUN + ["--cycles", "0.02", "--out", str(path), "--resume"]) == 2   # shorter than the file: refused


def test_resume_of_a_file_without_checkpoint_refuses_and_keeps_it(tmp_path, capsys):
    """Defect 3: --resume on an HDF5 file without a checkpoint overwrote it."""
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as h:
        h["data"] = np.arange(7)
    assert main(RUN + ["--out", str(path), "--resume"]) == 2
    assert "no checkpoint" in capsys.readouterr().err
    with h5py.File(path, "r") as h:
        assert list(h) == ["data"] and list(h["data"][:]) == list(range(7))


@pytest.mark.parametrize("grid", ["nan:10:5", "1,nan", "1:inf:3", "1:10:1000000000", "0:1:3"])
def test_sweep_grid_values_must_be_finite_positive_and_few_enough(tmp_path, capsys, grid):
    """Defect 6: a NaN in a grid was accepted and the sweep hung; a huge count ran out of memory."""
    t0 = time.perf_counter()
    rc = main(["sweep", "--nu", "0.8", "--ca", grid, "--de", "1", "--model", "qs", "--out", str(tmp_path / "s.csv"),
               "--no-progress"])
    assert rc == 2 and "--ca" in capsys.readouterr().err and time.perf_counter() - t0 < 5


def test_dt_below_the_solvers_dt_min_is_refused(tmp_path, capsys):
    """Defect 8: --dt 1e-12 was accepted and the run never ended."""
    assert main(RUN + ["--dt", "1e-12", "--out", str(tmp_path / "x.h5")]) == 2
    assert "dt_min" in capsys.readouterr().err
    with pytest.raises(ValueError, match="dt_min"):
        bisolver.SolverSettings(dt_initial=1e-12)


def test_existing_outputs_are_not_overwritten_without_overwrite(tmp_path, capsys):
    path = tmp_path / "run.h5"
    _short_run(path, cycles=0.02)
    before = path.read_bytes()
    assert main(RUN + ["--cycles", "0.02", "--out", str(path)]) == 2
    assert "--overwrite" in capsys.readouterr().err and path.read_bytes() == before
    png = tmp_path / "run.png"
    png.write_bytes(b"not a figure")
    assert main(["plot", str(path), "--out", str(png)]) == 2 and png.read_bytes() == b"not a figure"
    assert main(["plot", str(path), "--out", str(png), "--overwrite"]) == 0 and png.read_bytes()[:4] == b"\x89PNG"
    assert main(RUN + ["--cycles", "0.02", "--out", str(path), "--overwrite"]) == 0


@pytest.mark.parametrize("argv", [
    RUN + ["--out", "{missing}/run.h5"], ["shape", "--nu", "0.9", "--level", "1", "--out", "{missing}/v.vtk"],
    ["sweep", "--nu", "0.8", "--ca", "1", "--de", "1", "--model", "qs", "--out", "{missing}/s.csv"],
    ["accuracy", "--out", "{missing}"]])
def test_a_missing_output_folder_is_an_error_before_any_work(tmp_path, capsys, argv):
    argv = [a.replace("{missing}", str(tmp_path / "nope")) for a in argv]
    t0 = time.perf_counter()
    assert main(argv) == 2
    assert "does not exist" in capsys.readouterr().err and not (tmp_path / "nope").exists()
    assert time.perf_counter() - t0 < 5


def test_atomic_write_leaves_no_partial_file(tmp_path):
    target = tmp_path / "table.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("crash")
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]
    with atomic_write(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_run_says_what_it_kept_and_resumes_to_the_same_result(tmp_path, sig, code):
    path, ref = tmp_path / "run.h5", tmp_path / "ref.h5"
    argv = [sys.executable, "-m", "bisolver.commands.cli"] + RUN + ["--cycles", "0.6"]
    proc = subprocess.Popen(argv + ["--out", str(path)], stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline:   # wait until it has written a few rows past its first checkpoint
        time.sleep(0.5)
        try:
            with h5py.File(path, "r", locking=False) as h:
                if int(h.attrs.get("n_rows", 0)) > 10:
                    break
        except (OSError, KeyError):
            pass
    proc.send_signal(sig)
    err = proc.communicate(timeout=60)[1]
    assert proc.returncode == code, err
    assert "Traceback" not in err and "--resume" in err and len(err.strip().splitlines()) == 1
    assert not Path(str(path) + ".lock").exists()
    assert subprocess.run(argv + ["--out", str(path), "--resume"], capture_output=True).returncode == 0
    assert subprocess.run(argv + ["--out", str(ref)], capture_output=True).returncode == 0
    a, b = Trajectory.from_hdf5(path), Trajectory.from_hdf5(ref)
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.D, b.D)


def test_a_failure_inside_a_step_is_a_simulation_error_not_a_usage_error(tmp_path, capsys, monkeypatch):
    """A ValueError raised inside the solver after the inputs were checked (scipy's cKDTree on
    NaN coordinates did this in a remesh) is the run's failure: SimulationError, exit 3, the
    file kept up to its last checkpoint; not argparse's usage message and exit 2."""
    import bisolver.dynamics.stepper as stepper_module
    calls = {"n": 0}
    real = stepper_module.take_step

    def failing(*args, **kw):
        calls["n"] += 1
        if calls["n"] > 30:
            raise ValueError("'x' must be finite, check for nan or inf values")
        return real(*args, **kw)
    monkeypatch.setattr(stepper_module, "take_step", failing)
    out = tmp_path / "run.h5"
    assert main(RUN + ["--cycles", "0.5", "--out", str(out)]) == 3
    err = capsys.readouterr().err
    assert "internal error in the step" in err and "usage:" not in err
    assert _rows(out) >= 25     # what was written before the failure is kept


def _interrupt_inside_h5py(monkeypatch, name: str) -> None:
    """Deliver SIGINT right after the first call of ``h5py.<name>`` (e.g. "h5a.delete"): the
    moment between deleting an attribute or group and writing its replacement, where a Ctrl-C
    used to leave a record without ``n_rows`` (h5py replaces an attribute by delete and re-create)."""
    module_name, func = name.split(".")
    module = getattr(h5py, module_name)
    original = getattr(module, func)
    calls = {"n": 0}

    def interrupting(*args, **kwargs):
        out = original(*args, **kwargs)
        calls["n"] += 1
        if calls["n"] == 1:
            signal.raise_signal(signal.SIGINT)   # the Python handler runs at the next bytecode
        return out
    monkeypatch.setattr(module, func, interrupting)


def test_a_ctrl_c_while_a_row_is_written_leaves_the_row_count(tmp_path, monkeypatch):
    """The stokestrap experiment lost its n_rows once after SIGINT (CI at cfb9532): the signal
    arrived between h5py's delete and re-create of the attribute. A row is written whole or
    not at all, and the interruption comes after it."""
    path = tmp_path / "run.h5"
    f = bisolver.icosphere(1)[1]
    v = bisolver.icosphere(1)[0]
    w = TrajectoryWriter(path, {"nu": 0.9}, f)
    try:
        for k in range(3):
            w.append(float(k), vertices=v)
        _interrupt_inside_h5py(monkeypatch, "h5a.delete")
        with pytest.raises(KeyboardInterrupt):
            w.append(3.0, vertices=v)
    finally:
        monkeypatch.undo()
        w.close()
    assert _rows(path) == 4


def test_a_ctrl_c_while_a_checkpoint_is_replaced_leaves_a_whole_checkpoint(tmp_path, monkeypatch):
    """write_checkpoint deletes the old checkpoint group and writes the new one: a Ctrl-C in
    between left no checkpoint (``--resume`` then refused the run)."""
    path = tmp_path / "run.h5"
    f = bisolver.icosphere(1)[1]
    v = bisolver.icosphere(1)[0]
    w = TrajectoryWriter(path, {"nu": 0.9}, f)
    try:
        w.append(0.0, vertices=v)
        w.write_checkpoint(0.0, v, dt=1e-3)
        w.append(1.0, vertices=v)
        _interrupt_inside_h5py(monkeypatch, "h5a.create")   # the old group is gone, the new one bare
        with pytest.raises(KeyboardInterrupt):
            w.write_checkpoint(1.0, v + 1.0, dt=2e-3)
    finally:
        monkeypatch.undo()
        w.close()
    with h5py.File(path, "r") as h:
        g = h["checkpoint"]
        assert g.attrs["t"] == 1.0 and g.attrs["dt"] == 2e-3 and g.attrs["n_rows"] == 2
        np.testing.assert_array_equal(g["vertices"][:], v + 1.0)


def test_uninterrupted_holds_sigterm_and_ctrl_c_until_the_block_ends():
    """The commands turn SIGTERM into an exception (``subcommands.Terminated``): held back, it
    comes after the block, once, and the handlers are the same as before."""
    from bisolver.files import uninterrupted
    from bisolver.subcommands import Terminated, _raise_terminated

    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    done = []
    try:
        with pytest.raises(Terminated):
            with uninterrupted():
                signal.raise_signal(signal.SIGTERM)
                signal.raise_signal(signal.SIGINT)
                done.append("the block ran to its end")
        assert done == ["the block ran to its end"]
        assert signal.getsignal(signal.SIGTERM) is _raise_terminated
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    finally:
        signal.signal(signal.SIGTERM, previous)
