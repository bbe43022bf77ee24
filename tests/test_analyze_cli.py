"""analyze_stack and ``stokestrap analyze`` on a rendered stack of known shapes."""
from __future__ import annotations

import math
from dataclasses import replace

import h5py
import numpy as np
import pandas as pd
import pytest
import tifffile

import bisolver
import stokestrap
from stokestrap.cli import main
from stokestrap.imaging.axisymmetric import spheroid_area_volume

CAM = replace(stokestrap.Camera(shape=(256, 256)), membrane_photons_per_um2_s=2e5)
N_FRAMES = 6


def truth(k):
    """Frame k: a prolate spheroid (A, B, B) along x drifting in x, y."""
    A = 8.0 + 0.4 * k
    B = math.sqrt(8.0 ** 3 / A)            # constant volume
    return A, B, (1.0 + 0.3 * k, -0.5 * k)


@pytest.fixture(scope="module")
def stack_file(tmp_path_factory):
    v, f = bisolver.icosphere(4)
    v = np.asarray(v)
    frames = []
    for k in range(N_FRAMES):
        A, B, (x, y) = truth(k)
        frames.append(stokestrap.render_frame(v * np.array([A, B, B]) + np.array([x, y, 0]), f, CAM,
                                              rng=k, elapsed_s=k * CAM.exposure_s))
    p = tmp_path_factory.mktemp("stack") / "stack.tif"
    tifffile.imwrite(p, np.stack(frames), imagej=True, resolution=(1 / 0.16, 1 / 0.16),
                     metadata={"axes": "TYX", "unit": "um", "finterval": 0.03})
    return p


def test_analyze_stack_tracks_and_measures(stack_file):
    table = stokestrap.analyze_stack(stack_file)
    assert list(table.columns[:2]) == ["frame", "t_s"]
    for c in ("frame", "x_um", "y_um", "lx_um", "ly_um", "D", "nu", "a_um", "ok"):
        assert c in table.columns
    assert len(table) == N_FRAMES and table["ok"].all()
    assert table.attrs["pixel_size_um"] == pytest.approx(0.16)
    for k, row in table.iterrows():
        A, B, (x, y) = truth(k)
        area, vol = spheroid_area_volume(A, B)
        a = math.sqrt(area / (4 * math.pi))
        assert abs(row.x_um - x) < 0.05 and abs(row.y_um - y) < 0.05
        assert abs(row.D - (A - B) / (A + B)) < 0.005
        assert abs(row.nu - 3 * vol / (4 * math.pi * a ** 3)) < 0.01
        assert abs(row.a_um / a - 1) < 0.01
    assert table["t_s"].iloc[-1] == pytest.approx(0.03 * (N_FRAMES - 1))


def test_pixel_size_override_scales_lengths(stack_file):
    t1 = stokestrap.analyze_stack(stack_file)
    t2 = stokestrap.analyze_stack(stack_file, pixel_size_um=0.32)
    assert np.allclose(t2["a_um"], 2 * t1["a_um"], rtol=1e-9)
    assert np.allclose(t2["D"], t1["D"], atol=1e-12)
    with pytest.raises(ValueError, match="pixel_size_um"):
        stokestrap.analyze_stack(stack_file, pixel_size_um=-1.0)


def test_cli_csv_and_hdf5(stack_file, tmp_path, capsys):
    out = tmp_path / "t.csv"
    assert main(["analyze", str(stack_file), "--out", str(out), "--no-progress"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("analyze: 6 frames") and "6 ok" in last
    df = pd.read_csv(out)
    assert len(df) == N_FRAMES and df["ok"].all()
    png = tmp_path / "check.png"
    assert main(["analyze", str(stack_file), "--out", str(out), "--overlay", str(png), "--no-progress"]) == 2
    assert "--overwrite" in capsys.readouterr().err           # the table exists: refused, not replaced
    assert main(["analyze", str(stack_file), "--out", str(out), "--overlay", str(png), "--no-progress",
                 "--overwrite"]) == 0
    assert png.stat().st_size > 1000
    capsys.readouterr()
    h5 = tmp_path / "t.h5"
    assert main(["analyze", str(stack_file), "--pixel-size", "0.16", "--out", str(h5), "--no-progress"]) == 0
    with h5py.File(h5) as h:
        assert np.allclose(h["table/D"][:], df["D"].to_numpy())
        assert h.attrs["pixel_size_um"] == pytest.approx(0.16)


@pytest.mark.parametrize("argv,name", [
    (["--out", "t.txt"], "--out"),
    (["--pixel-size", "-2", "--out", "t.csv"], "--pixel-size"),
    (["--modes", "99", "--out", "t.csv"], "--modes"),
    (["--overlay", "t.jpg", "--out", "t.csv"], "--overlay"),
])
def test_cli_bad_parameters_exit_2(stack_file, tmp_path, capsys, argv, name):
    argv = [a if not a.startswith("t.") else str(tmp_path / a) for a in argv]
    assert main(["analyze", str(stack_file), *argv]) == 2
    assert name in capsys.readouterr().err


def test_cli_bad_files_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.tif"
    bad.write_text("not an image")
    assert main(["analyze", str(bad), "--out", str(tmp_path / "o.csv")]) == 2
    assert "stack:" in capsys.readouterr().err
    assert main(["analyze", str(tmp_path / "missing.tif"), "--out", str(tmp_path / "o.csv")]) == 2
    assert "no such file" in capsys.readouterr().err
    nopx = tmp_path / "nopx.tif"
    tifffile.imwrite(nopx, np.zeros((32, 32), np.uint16))
    assert main(["analyze", str(nopx), "--out", str(tmp_path / "o.csv")]) == 2
    assert "--pixel-size" in capsys.readouterr().err


@pytest.mark.real_data
def test_cli_on_a_damaged_real_file(real_guv_dir, tmp_path, capsys):
    out = tmp_path / "real.csv"
    assert main(["analyze", str(real_guv_dir / "confocal-field-p1.tif"), "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "warning: series reader failed" in text
    df = pd.read_csv(out)
    assert len(df) == 1
    assert 3.0 < df["a_um"].iloc[0] < 25.0         # a GUV of the stated 10-35 um diameters
