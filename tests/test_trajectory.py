"""Trajectory container and its incremental HDF5 file (contract layout, survives a crash)."""
import h5py
import numpy as np
import pytest

import bisolver
from bisolver.dynamics.trajectory import Trajectory, TrajectoryWriter, read_checkpoint


def _ellipsoid(ax, ay, az, level=2):
    v, f = bisolver.icosphere(level)
    return v * np.array([ax, ay, az]), f


def test_rows_measure_the_shape():
    v, f = _ellipsoid(1.5, 1.0, 0.8)
    tr = Trajectory.empty({"nu": 0.9}, f)
    S = np.diag([1.0, -2.0, 0.5])
    tr.append(0.0, vertices=v, S=S, Ca_x=-1.0)
    assert tr.lx[0] == pytest.approx(3.0) and tr.ly[0] == pytest.approx(2.0)
    assert tr.D[0] == pytest.approx(0.2)
    assert tr.N1[0] == pytest.approx(3.0) and tr.N2[0] == pytest.approx(-2.5)
    assert tr.S.shape == (1, 3, 3)


def test_writer_is_readable_before_close_and_round_trips(tmp_path):
    v, f = _ellipsoid(1.2, 1.0, 0.9)
    path = tmp_path / "run.h5"
    w = TrajectoryWriter(path, {"nu": 0.95, "Ca": 2.0, "De": 1.0, "lam": 1.0, "level": 2, "settings": {"tol": 1e-3}}, f)
    for k in range(5):
        w.append(0.1 * k, vertices=v * (1 + 0.01 * k), S=np.eye(3) * k, Ca_x=k)
        if k % 2 == 0:
            w.add_shape(0.1 * k, v)
    w.write_checkpoint(0.4, v, dt=0.01)
    w.close()
    tr = Trajectory.from_hdf5(path)
    assert len(tr) == 5 and tr.t[-1] == pytest.approx(0.4)
    assert tr.attrs["nu"] == 0.95 and "package_version" in tr.attrs
    assert len(tr.shape_t) == 3
    np.testing.assert_allclose(tr.S[3], 3 * np.eye(3))
    ck = read_checkpoint(path)
    assert ck["t"] == 0.4 and ck["dt"] == 0.01 and ck["vertices"].shape == v.shape
    for name in ("t", "D", "lx", "ly", "lz", "area", "volume", "Ca_x", "N1", "N2", "S", "shapes/faces"):
        with h5py.File(path, "r") as h:
            assert name in h


def test_resume_truncates_rows_after_checkpoint(tmp_path):
    v, f = _ellipsoid(1.1, 1.0, 1.0)
    path = tmp_path / "run.h5"
    with TrajectoryWriter(path, {}, f) as w:
        for k in range(3):
            w.append(k, vertices=v)
        w.write_checkpoint(2, v)
        w.append(3, vertices=v)
    tr = Trajectory.from_hdf5(path)
    w2 = TrajectoryWriter(path, mode="a")
    assert len(tr) == 4
    w2.truncate(read_checkpoint(path)["n_rows"])
    w2.append(3.5, vertices=v)
    w2.close()
    np.testing.assert_allclose(Trajectory.from_hdf5(path).t, [0, 1, 2, 3.5])


def test_a_killed_writer_leaves_a_readable_file(tmp_path):
    """The process dies without closing the file: every flushed row is still there."""
    import subprocess
    import sys
    path = tmp_path / "killed.h5"
    code = f"""
import os, numpy as np, bisolver
from bisolver.dynamics.trajectory import TrajectoryWriter
v, f = bisolver.icosphere(1)
w = TrajectoryWriter({str(path)!r}, {{"nu": 1.0}}, f)
for k in range(7):
    w.append(0.5 * k, vertices=v * (1 + 0.1 * k))
os._exit(9)   # no close, no atexit: as if killed
"""
    r = subprocess.run([sys.executable, "-c", code])
    assert r.returncode == 9
    tr = Trajectory.from_hdf5(path)
    assert len(tr) == 7
    assert tr.t[-1] == pytest.approx(3.0)
    assert tr.area[-1] / tr.area[0] == pytest.approx(1.6 ** 2)
