"""Run and experiment files open in xarray with named dimensions and units, the CONTRACT layout
reads as before, and result objects convert to xarray/pandas and print in one line."""
import h5py
import numpy as np
import pytest

import bisolver
import stokestrap
from bisolver.dynamics.trajectory import SERIES, Trajectory, TrajectoryWriter
from stokestrap.experiment.recording import SERIES as EXP_SERIES, read_experiment

xr = pytest.importorskip("xarray")
pytest.importorskip("h5netcdf")


def _trajectory(n=30, k=5):
    v, f = bisolver.icosphere(1)
    tr = Trajectory.empty({"nu": 0.9, "Ca": 10.0, "De": 2.0, "lam": 1.0, "level": 1}, f)
    for t in np.linspace(0, 0.5, n):
        s = np.sin(4 * np.pi * t)
        vv = v * np.array([1 + 0.2 * s, 1 - 0.2 * s, 1.0])
        tr.append(t, vertices=vv, S=np.arange(9.0).reshape(3, 3) * s, Ca_x=-10 * s)
    for t in np.linspace(0, 0.5, k):
        tr.add_shape(t, v * (1 + t))
    return tr


def test_run_file_opens_in_xarray_with_dimensions_and_units(tmp_path):
    path = tmp_path / "run.h5"
    tr = _trajectory()
    tr.to_hdf5(path)
    ds = xr.open_dataset(path, engine="h5netcdf")
    assert ds["D"].dims == ("t",) and ds["S"].dims == ("t", "i", "j")
    assert list(ds["i"].values) == ["x", "y", "z"]
    assert ds["t"].attrs["units"] == "mu_out a^3 / kappa" and ds["lx"].attrs["units"] == "a"
    assert ds["volume"].attrs["units"] == "a^3" and ds["D"].attrs["units"] == "1"
    assert np.array_equal(ds["t"].values, tr.t) and np.array_equal(ds["S"].values, tr.S)
    assert float(ds["S"].sel(i="x", j="y")[7]) == tr.S[7, 0, 1]
    assert ds.attrs["Ca"] == 10.0 and ds.attrs["level"] == 1
    shapes = xr.open_dataset(path, engine="h5netcdf", group="shapes")
    assert shapes["vertices"].dims == ("t", "vertex", "xyz") and shapes["faces"].dims == ("face", "corner")
    assert shapes["vertices"].shape == (5, 42, 3) and shapes["t"].attrs["units"] == "mu_out a^3 / kappa"
    ds.close(), shapes.close()


def test_the_contract_layout_reads_as_before(tmp_path):
    path = tmp_path / "run.h5"
    tr = _trajectory()
    tr.to_hdf5(path)
    with h5py.File(path, "r") as h:
        for name in SERIES:
            assert h[name].shape == (30,) and h[name].dtype == np.float64
        assert h["S"].shape == (30, 3, 3)
        assert h["shapes/t"].shape == (5,) and h["shapes/vertices"].shape == (5, 42, 3)
        assert h["shapes/faces"].shape == (80, 3)
        assert np.array_equal(h["D"][:], tr.D)
        assert {"nu", "Ca", "De", "lam", "level", "package_version"} <= set(h.attrs)
    back = Trajectory.from_hdf5(path)
    assert np.array_equal(back.S, tr.S) and np.array_equal(back.shape_vertices, tr.shape_vertices)


def test_continuing_an_unlabelled_file_labels_it(tmp_path):
    """A run file written before the labels: a resumed writer adds them, values untouched."""
    path = tmp_path / "old.h5"
    tr = _trajectory(n=4, k=0)
    with h5py.File(path, "w") as h:
        for name in SERIES:
            h.create_dataset(name, data=getattr(tr, name), maxshape=(None,), chunks=(256,))
        h.create_dataset("S", data=tr.S, maxshape=(None, 3, 3), chunks=(256, 3, 3))
        h.attrs["n_rows"] = 4
        h.create_group("shapes").create_dataset("faces", data=tr.faces)
    with TrajectoryWriter(path, mode="a") as w:
        w.append(0.6, vertices=tr.final_vertices, S=np.eye(3), Ca_x=1.0)
    ds = xr.open_dataset(path, engine="h5netcdf")
    assert ds.sizes["t"] == 5 and ds["S"].dims == ("t", "i", "j")
    assert np.array_equal(ds["D"].values[:4], tr.D) and ds["t"].values[-1] == 0.6
    ds.close()


def test_trajectory_to_xarray_and_dataframe():
    tr = _trajectory()
    ds = tr.to_xarray()
    assert ds["S"].dims == ("t", "i", "j") and ds["shape_vertices"].dims == ("t_shape", "vertex", "xyz")
    assert ds["N1"].attrs["units"] == "1" and np.array_equal(ds["N1"].values, tr.N1)
    df = tr.to_dataframe()
    assert df.index.name == "t" and len(df) == 30
    assert np.array_equal(df["S_xy"].to_numpy(), tr.S[:, 0, 1]) and np.array_equal(df["lz"].to_numpy(), tr.lz)
    assert df.attrs["units"]["lx"] == "a" and df.attrs["Ca"] == 10.0
    text = repr(tr)
    assert text.startswith("Trajectory(30 rows") and "5 snapshots" in text and "Ca=10" in text
    assert "\n" not in text and len(text) < 200


def test_experiment_file_opens_in_xarray_with_dimensions_and_units(tmp_path):
    s = stokestrap.Scene.from_dict({
        "vesicle": {"model": "quasi-spherical", "radius_um": 5.0, "nu": 0.95},
        "protocol": {"Ca": 20.0, "De": 10.0, "cycles": 0.25, "equilibration_s": 0.1},
        "imaging": {"mode": "rendered", "save_frames": True, "camera": {"shape": [96, 96]}}})
    path = tmp_path / "exp.h5"
    res = stokestrap.run_experiment(s, out=path)
    ds = xr.open_dataset(path, engine="h5netcdf")
    assert ds["position_um"].dims == ("t_s", "xy") and ds["command_pa"].dims == ("t_s", "port")
    assert list(ds["port"].values) == ["left", "right", "bottom", "top"]
    assert ds["t_s"].attrs["units"] == "s" and ds["command_pa"].attrs["units"] == "Pa"
    assert ds["eps_x_per_s"].attrs["units"] == "1/s" and ds["a_true_um"].attrs["units"] == "um"
    assert ds["solve_ms"].attrs["units"] == "ms" and ds["D_true"].attrs["units"] == "1"
    assert ds["frames"].dims == ("frame", "row", "col") and ds["frames"].shape[1:] == (96, 96)
    assert np.array_equal(ds["pressure_pa"].sel(port="top").values, res.series["pressure_pa"][:, 3])
    ds.close()
    rec = read_experiment(path)        # the reader of the layout sees what it saw before
    assert set(EXP_SERIES) <= set(rec) and rec["command_pa"].shape == (len(res.series["t_s"]), 4)
    # the in-memory result
    df = res.to_dataframe()
    assert df.index.name == "t_s" and len(df) == len(res.series["t_s"])
    assert np.array_equal(df["position_y_um"].to_numpy(), res.series["position_um"][:, 1])
    assert np.array_equal(df["command_bottom_pa"].to_numpy(), res.series["command_pa"][:, 2])
    assert df.attrs["units"]["command_bottom_pa"] == "Pa" and df.attrs["units"]["D_true"] == "1"
    xs = res.to_xarray()
    assert xs["estimate_um"].dims == ("t_s", "xy") and xs.attrs["trapped"] in (0, 1)
    for obj, head in ((res, "ExperimentResult("), (res.trap, "TrapResult(")):
        text = repr(obj)
        assert text.startswith(head) and "\n" not in text and len(text) < 300
    assert len(res.trap.to_dataframe()) == len(res.trap.t_s)


def test_a_sweep_spec_prints_its_grid_not_its_points():
    from bisolver.analysis.sweep import SweepSpec
    spec = SweepSpec(nu=0.8, Ca=[float(c) for c in range(1, 9)], De=[float(d) for d in range(1, 9)], model="qs")
    assert len(spec.points) == 64 and "SweepPoint" not in repr(spec) and len(repr(spec)) < 300
