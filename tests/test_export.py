"""bisolver export: the shape history as an XDMF time series (read back with meshio), both
layouts of shapes/, and bisolver run's default snapshots that plot --snapshots needs."""
import h5py
import numpy as np
import pytest

import bisolver
from bisolver.commands.cli import main
from bisolver.dynamics.snapshots import count_snapshots, read_snapshots
from bisolver.dynamics.trajectory import Trajectory

meshio = pytest.importorskip("meshio")


def _run_file(path, n=12, De=2.0):
    """A synthetic run: an icosphere stretched in x and squeezed in y over one period."""
    v, f = bisolver.icosphere(2)
    tr = Trajectory.empty({"nu": 0.9, "Ca": 10.0, "De": De, "lam": 1.0, "level": 2}, f)
    for t in np.linspace(0, 1 / De, n):
        s = np.sin(2 * np.pi * De * t)
        vv = v * np.array([1 + 0.3 * s, 1 - 0.3 * s, 1.0])
        tr.append(t, vertices=vv, Ca_x=-10 * s)
        tr.add_shape(t, vv)
    tr.to_hdf5(path)
    return tr


def _read_xdmf(path):
    with meshio.xdmf.TimeSeriesReader(str(path)) as r:
        points, cells = r.read_points_cells()
        steps = [r.read_data(k) for k in range(r.num_steps)]
    return points, cells, steps


def test_export_writes_a_time_series_that_meshio_reads_back(tmp_path, capsys):
    tr = _run_file(tmp_path / "run.h5")
    out = tmp_path / "run.xdmf"
    assert main(["export", str(tmp_path / "run.h5"), "--out", str(out), "--no-progress"]) == 0
    assert "export: 12 shapes" in capsys.readouterr().out
    points, cells, steps = _read_xdmf(out)
    assert np.allclose(points, tr.shape_vertices[0])
    assert cells[0].type == "triangle" and np.array_equal(cells[0].data, tr.faces)
    assert [t for t, _, _ in steps] == pytest.approx(tr.shape_t)
    for (t, pd, _), v in zip(steps, tr.shape_vertices):      # every step moves: its own geometry
        assert np.allclose(points + pd["displacement"], v)
    assert np.abs(steps[3][1]["displacement"]).max() > 0.2
    # each step's grid points at its own vertices (ParaView plays the shape, not a still mesh)
    with h5py.File(tmp_path / "run.xdmf.h5") as h:
        assert len(h["vertices"]) == 12 and np.allclose(h["vertices/00005"][()], tr.shape_vertices[5])
    text = out.read_text()
    assert text.count("<Geometry") == 12 and "run.xdmf.h5:/vertices/00011" in text


def test_export_refuses_what_the_file_rules_refuse(tmp_path, capsys):
    _run_file(tmp_path / "run.h5")
    assert main(["export", str(tmp_path / "run.h5"), "--out", str(tmp_path / "run.vtk")]) == 2
    assert "--out" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "run.h5"), "--out", str(tmp_path / "a.xdmf"), "--no-progress"]) == 0
    assert main(["export", str(tmp_path / "run.h5"), "--out", str(tmp_path / "a.xdmf")]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "nope.h5"), "--out", str(tmp_path / "b.xdmf")]) == 2
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as h:
        h["t"] = np.zeros(3)
    assert main(["export", str(empty), "--out", str(tmp_path / "c.xdmf")]) == 2
    assert "no shape snapshots" in capsys.readouterr().err


def test_snapshots_are_read_from_the_remeshing_layout_too(tmp_path):
    """shapes/00000/{vertices, faces} with attribute t, N changing between snapshots."""
    path = tmp_path / "remeshed.h5"
    shapes = []
    with h5py.File(path, "w") as h:
        for k, level in enumerate((1, 2, 2)):
            v, f = bisolver.icosphere(level)
            v = v * (1 + 0.1 * k)
            g = h.create_group(f"shapes/{k:05d}")
            g.attrs["t"] = 0.5 * k
            g["vertices"], g["faces"] = v, f
            shapes.append((v, f))
    snaps = read_snapshots(path)
    assert count_snapshots(path) == 3 and [s.t for s in snaps] == [0.0, 0.5, 1.0]
    assert [len(s.vertices) for s in snaps] == [42, 162, 162]
    out = tmp_path / "remeshed.xdmf"
    assert main(["export", str(path), "--out", str(out), "--no-progress"]) == 0
    assert out.read_text().count("<Topology") == 3      # each mesh is its own topology
    with h5py.File(tmp_path / "remeshed.xdmf.h5") as h:
        assert set(h["faces"]) == {"00000", "00001"}    # an unchanged mesh is written once
        assert np.allclose(h["vertices/00002"][()], shapes[2][0])


def test_run_stores_about_16_snapshots_per_period_by_default(tmp_path, capsys):
    """One at the first step on or after every T/16 (34 coarse steps here: 13 snapshots)."""
    out = tmp_path / "run.h5"
    assert main(["run", "--nu", "0.95", "--ca", "2", "--de", "8", "--cycles", "1", "--level", "1",
                 "--out", str(out), "--no-progress"]) == 0
    tr = Trajectory.from_hdf5(out)
    ts = np.asarray(tr.shape_t)
    assert len(ts) >= 12 and ts[0] == 0 and ts[-1] == pytest.approx(1 / 8)
    assert np.all(np.diff(ts) > 0) and np.max(np.diff(ts)) < 2 / (16 * 8)
    capsys.readouterr()
    assert main(["plot", str(out), "--snapshots", str(tmp_path / "s.png")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_plot_warns_when_the_file_has_too_few_snapshots(tmp_path, capsys):
    from bisolver.analysis.plots import plot_snapshots
    tr = _run_file(tmp_path / "few.h5", n=3)
    assert main(["plot", str(tmp_path / "few.h5"), "--snapshots", str(tmp_path / "s.png")]) == 0
    err = capsys.readouterr().err
    assert "warning: only 3 distinct shape snapshot(s) in the last cycle" in err and "--snapshot-every" in err
    with pytest.warns(UserWarning, match="only 3"):
        fig = plot_snapshots(tr)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["t = 0.00 T", "t = 0.50 T", "t = 1.00 T"]     # no copies of one shape
