"""``stokestrap detect`` (every vesicle of a field, from the command line) and ``analyze`` on a field."""
from __future__ import annotations

import importlib.util
import warnings
from dataclasses import replace

import h5py
import numpy as np
import pandas as pd
import pytest
import tifffile

import bisolver
import stokestrap
from stokestrap.cli import main

PX = 0.24
CAM = replace(stokestrap.Camera(shape=(320, 400), pixel_size_um=PX, sectioning="confocal"),
              membrane_photons_per_um2_s=6e5)
# (x, y, radius) um about the image centre: a touching pair and an isolated small vesicle
TRUTH = [(-20.0, -8.0, 9.0), (-0.5, -8.0, 10.0), (25.0, 15.0, 6.0)]


def render_field(truth, rng=0, camera=CAM):
    v, f = bisolver.icosphere(4)
    v = np.asarray(v)
    vs, fs = [], []
    for k, (x, y, r) in enumerate(truth):
        vs.append(v * r + np.array([x, y, 0.0]))
        fs.append(np.asarray(f) + k * len(v))
    return stokestrap.render_frame(np.vstack(vs), np.vstack(fs), camera, rng=rng)


def fiji_um(x_um, y_um, camera=CAM):
    """Lab um about the image centre -> um from the image's top-left corner (Fiji)."""
    H, W = camera.shape
    return x_um + W * camera.pixel_size_um / 2, y_um + H * camera.pixel_size_um / 2


@pytest.fixture(scope="module")
def field_file(tmp_path_factory):
    p = tmp_path_factory.mktemp("field") / "field.tif"
    tifffile.imwrite(p, render_field(TRUTH), imagej=True, resolution=(1 / PX, 1 / PX), metadata={"unit": "um"})
    return p


def test_detect_cli_on_a_synthetic_field(field_file, tmp_path, capsys):
    out, png = tmp_path / "t.csv", tmp_path / "o.png"
    assert main(["detect", str(field_file), "--out", str(out), "--overlay", str(png), "--no-progress"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("detect: 3 vesicles in 1 frame") and "2 touching" in last
    t = pd.read_csv(out, keep_default_na=False)
    assert len(t) == 3 and (t["frame"] == 0).all() and list(t["vesicle"]) == [0, 1, 2]
    for x, y, r in TRUTH:
        i = int(np.argmin(np.hypot(t.x_um - x, t.y_um - y)))
        assert np.hypot(t.x_um[i] - x, t.y_um[i] - y) < 0.3
        assert abs(t.radius_um[i] / r - 1) < 0.02 and abs(t.a_um[i] / r - 1) < 0.02
        assert abs(t.D[i]) < 0.01 and abs(t.nu[i] - 1) < 0.01
        assert ("touching" in t["flags"][i]) == (x < 0)
    # Fiji coordinates: um from the image's top-left corner, pixel centres at (i + 0.5) pixels
    for x, y, r in TRUTH:
        fx, fy = fiji_um(x, y)
        assert np.hypot(t.x - fx, t.y - fy).min() < 0.3
    assert np.allclose(t.x, (t.x_px + 0.5) * PX) and np.allclose(t.y, (t.y_px + 0.5) * PX)
    H, W = CAM.shape
    assert np.allclose(t.x - t.x_um, W * PX / 2) and np.allclose(t.y - t.y_um, H * PX / 2)
    assert png.stat().st_size > 1000
    # the rules of every command: the table exists -> refused without --overwrite
    assert main(["detect", str(field_file), "--out", str(out), "--no-progress"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    h5 = tmp_path / "t.h5"
    assert main(["detect", str(field_file), "--out", str(h5), "--no-progress"]) == 0
    with h5py.File(h5) as h:
        assert np.array_equal(h["table/x_um"][:], t["x_um"].to_numpy())
        assert h.attrs["pixel_size_um"] == pytest.approx(PX)


@pytest.mark.parametrize("argv,name", [
    (["--out", "t.txt"], "--out"),
    (["--pixel-size", "0", "--out", "t.csv"], "--pixel-size"),
    (["--min-radius", "-1", "--out", "t.csv"], "--min-radius"),
    (["--min-radius", "40", "--out", "t.csv"], "--min-radius"),
    (["--overlay", "t.jpg", "--out", "t.csv"], "--overlay"),
    (["--overlay", "t.csv", "--out", "t.csv"], "--overlay"),
])
def test_detect_cli_bad_parameters_exit_2(field_file, tmp_path, capsys, argv, name):
    argv = [a if not a.startswith("t.") else str(tmp_path / a) for a in argv]
    assert main(["detect", str(field_file), *argv, "--no-progress"]) == 2
    assert name in capsys.readouterr().err
    assert not (tmp_path / "t.csv").exists()


def test_detect_cli_refuses_its_input_and_unreadable_files(field_file, tmp_path, capsys):
    assert main(["detect", str(field_file), "--out", str(field_file), "--overwrite"]) == 2
    assert "is the input" in capsys.readouterr().err
    bad = tmp_path / "bad.tif"
    bad.write_text("not an image")
    assert main(["detect", str(bad), "--out", str(tmp_path / "o.csv")]) == 2
    assert "stack:" in capsys.readouterr().err
    nopx = tmp_path / "nopx.tif"
    tifffile.imwrite(nopx, np.zeros((32, 32), np.uint16))
    assert main(["detect", str(nopx), "--out", str(tmp_path / "o.csv")]) == 2
    assert "--pixel-size" in capsys.readouterr().err


def test_analyze_says_it_is_a_field_and_follows_the_vesicle_at(field_file, tmp_path, capsys):
    out = tmp_path / "a.csv"
    assert main(["analyze", str(field_file), "--out", str(out), "--no-progress"]) == 0
    text = capsys.readouterr().out
    assert "field of 3 vesicles" in text and "--at" in text
    for k, (x, y, r) in enumerate(TRUTH):
        fx, fy = fiji_um(x, y)
        assert main(["analyze", str(field_file), "--out", str(out), "--at", f"{fx + 2.0},{fy - 1.0}",
                     "--overwrite", "--no-progress"]) == 0
        assert "chosen by --at" in capsys.readouterr().out
        row = pd.read_csv(out).iloc[0]
        assert row.ok and np.hypot(row.x_um - x, row.y_um - y) < 0.3 and abs(row.a_um / r - 1) < 0.02
        assert np.hypot(row.x - fx, row.y - fy) < 0.3                      # analyze's Fiji columns
    # a point outside every vesicle is refused, naming --at
    assert main(["analyze", str(field_file), "--out", str(out), "--at", "3,3", "--overwrite", "--no-progress"]) == 2
    assert "--at" in capsys.readouterr().err
    assert main(["analyze", str(field_file), "--out", str(out), "--at", "3", "--overwrite", "--no-progress"]) == 2
    assert "--at: must be X,Y" in capsys.readouterr().err
    table = stokestrap.analyze_stack(field_file)
    assert table.attrs["rings_in_first_frame"] == 3


@pytest.mark.real_data
def test_real_field_through_the_command_gives_detect_vesicles_rings(real_guv_dir, tmp_path, capsys):
    """confocal-field-p1.tif through ``stokestrap detect``: the rings detect_vesicles finds, to the bit."""
    path = real_guv_dir / "confocal-field-p1.tif"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        frames, meta = stokestrap.read_stack(path)
    ref = stokestrap.detect_vesicles(frames[0], pixel_size_um=meta.pixel_size_um)
    out, png = tmp_path / "p1.csv", tmp_path / "p1.png"
    assert main(["detect", str(path), "--out", str(out), "--overlay", str(png), "--no-progress"]) == 0
    assert f"detect: {len(ref)} vesicles in 1 frame" in capsys.readouterr().out
    t = pd.read_csv(out, keep_default_na=False)
    assert len(t) == len(ref) >= 45
    for col in ref.columns:
        if ref[col].dtype == bool:
            assert (t[col].to_numpy() == ref[col].to_numpy()).all(), col
        else:
            assert np.array_equal(t[col].to_numpy(), ref[col].to_numpy()), col     # CSV keeps every bit
    assert (t["flags"] == "").sum() + t["touching"].sum() >= len(t)       # a clean ring or a touching one, mostly
    assert png.stat().st_size > 10000


def test_image_coordinates_fiji_convention():
    from stokestrap.image_coordinates import image_um_to_pixel, pixel_to_image_um, pixel_to_lab_um
    assert pixel_to_image_um(0, 0, 0.5) == (0.25, 0.25)                 # the top-left pixel's centre
    x, y = pixel_to_image_um(np.array([3.0, 10.25]), np.array([7.0, 0.0]), 0.2)
    assert np.allclose(image_um_to_pixel(x, y, 0.2), ([3.0, 10.25], [7.0, 0.0]))
    # lab (optical-axis) coordinates put 0 at the image centre, Fiji's at the corner
    H, W = 40, 60
    lx, ly = pixel_to_lab_um((W - 1) / 2, (H - 1) / 2, (H, W), 0.2)
    fx, fy = pixel_to_image_um((W - 1) / 2, (H - 1) / 2, 0.2)
    assert (lx, ly) == (0.0, 0.0) and np.allclose((fx, fy), (W * 0.1, H * 0.1))


# a time-lapse: A moves down-right, B moves up past it (so the order in which the detector lists
# them swaps), steps of 2.5 and 3 um, within the default search range (half the median radius, 3.5 um); C stays and elongates (D(t) grows); (x, y, A, B) um with A along x, B the other axes
N_T = 5


def moving(k):
    a_c = 6.0 * (1.0 + 0.06 * k)
    return [(-25.0 + 2.0 * k, -6.0 + 1.5 * k, 7.0, 7.0), (8.0, 10.0 - 3.0 * k, 8.0, 8.0),
            (28.0, -18.0, a_c, (6.0 ** 3 / a_c) ** 0.5)]


@pytest.fixture(scope="module")
def timelapse_file(tmp_path_factory):
    v, f = bisolver.icosphere(4)
    v = np.asarray(v)
    frames = []
    for k in range(N_T):
        vs, fs = [], []
        for j, (x, y, A, B) in enumerate(moving(k)):
            vs.append(v * np.array([A, B, B]) + np.array([x, y, 0.0]))
            fs.append(np.asarray(f) + j * len(v))
        frames.append(stokestrap.render_frame(np.vstack(vs), np.vstack(fs), CAM, rng=k))
    p = tmp_path_factory.mktemp("timelapse") / "timelapse.tif"
    tifffile.imwrite(p, np.stack(frames), imagej=True, resolution=(1 / PX, 1 / PX),
                     metadata={"axes": "TYX", "unit": "um", "finterval": 0.5})
    return p


def test_timelapse_links_every_vesicle_and_gives_D_of_t(timelapse_file, tmp_path, capsys):
    pytest.importorskip("trackpy")
    out = tmp_path / "t.csv"
    assert main(["detect", str(timelapse_file), "--out", str(out), "--no-progress"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert f"in {N_T} frames" in last and "linked into 3 tracks (3 in every frame" in last
    t = pd.read_csv(out, keep_default_na=False)
    assert len(t) == 3 * N_T and sorted(t["particle"].unique()) == [0, 1, 2]
    assert np.allclose(t["t_s"], 0.5 * t["frame"])
    order = [list(t[t.frame == k].sort_values("vesicle")["particle"]) for k in range(N_T)]
    assert order[0] != order[-1]               # the detector's order changed: the ids come from linking
    for j in range(3):
        truth = [fiji_um(*moving(k)[j][:2]) for k in range(N_T)]
        track = t[t.particle == t.particle[np.argmin(np.hypot(t.x - truth[0][0], t.y - truth[0][1]))]]
        track = track.sort_values("frame")
        assert list(track["frame"]) == list(range(N_T))
        assert np.hypot(track.x - [p[0] for p in truth], track.y - [p[1] for p in truth]).max() < 0.3
        D_true = [(m[j][2] - m[j][3]) / (m[j][2] + m[j][3]) for m in map(moving, range(N_T))]
        assert np.abs(track["D"].to_numpy() - D_true).max() < 0.01
    grows = t[t.particle == t.loc[t.x.idxmax(), "particle"]].sort_values("frame")["D"].to_numpy()
    assert (np.diff(grows) > 0).all() and grows[-1] > 0.1          # C's D(t) grows
    # too short a search range breaks the tracks apart; --no-link leaves them out
    assert main(["detect", str(timelapse_file), "--out", str(out), "--overwrite", "--search-range", "0.5",
                 "--memory", "0", "--no-progress"]) == 0
    assert pd.read_csv(out)["particle"].nunique() > 3
    capsys.readouterr()
    assert main(["detect", str(timelapse_file), "--out", str(out), "--overwrite", "--no-link", "--no-progress"]) == 0
    assert "particle" not in pd.read_csv(out).columns and "linked" not in capsys.readouterr().out
    assert main(["detect", str(timelapse_file), "--out", str(out), "--overwrite", "--memory", "-1"]) == 2
    assert "--memory" in capsys.readouterr().err


def test_timelapse_without_trackpy_says_so(timelapse_file, monkeypatch):
    import builtins

    from stokestrap.imaging import fields
    real_import = builtins.__import__

    def no_trackpy(name, *a, **k):
        if name == "trackpy" or name.startswith("trackpy."):
            raise ImportError("No module named 'trackpy'")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_trackpy)
    found = fields.detect_fields(timelapse_file)
    assert "particle" not in found.table and len(found.table) == 3 * N_T
    assert any("stokestrap[tracking]" in w for w in found.table.attrs["warnings"])
    with pytest.raises(ImportError, match=r"stokestrap\[tracking\]"):
        fields.detect_fields(timelapse_file, link=True)


def _polygon_centroid(xy):
    x, y = xy[:, 0], xy[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    A = cross.sum() / 2
    return ((x + np.roll(x, -1)) * cross).sum() / (6 * A), ((y + np.roll(y, -1)) * cross).sum() / (6 * A)


def test_rois_open_as_imagej_rois_on_the_rings(field_file, timelapse_file, tmp_path, capsys):
    roifile = pytest.importorskip("roifile")
    out, zp = tmp_path / "t.csv", tmp_path / "rois.zip"
    assert main(["detect", str(field_file), "--out", str(out), "--rois", str(zp), "--no-progress"]) == 0
    t = pd.read_csv(out, keep_default_na=False)
    rois = roifile.roiread(zp)
    assert [r.name for r in rois] == [f"f0000-v{v:03d}" for v in t["vesicle"]]
    for roi, row in zip(rois, t.itertuples()):
        xy = roi.coordinates()                       # ImageJ pixels: the top-left pixel's centre at (0.5, 0.5)
        assert roi.roitype == roifile.ROI_TYPE.FREEHAND and len(xy) == 256 and roi.position == 0
        cx, cy = _polygon_centroid(xy)
        assert np.hypot(cx * PX - row.x, cy * PX - row.y) < 0.02          # Fiji's centroid is the table's x, y
        r = np.hypot(xy[:, 0] - cx, xy[:, 1] - cy) * PX
        assert abs(r.mean() / row.radius_um - 1) < 0.01
    # the refusal rules hold for --rois too
    assert main(["detect", str(field_file), "--out", str(tmp_path / "u.csv"), "--rois", str(zp)]) == 2
    assert "--rois" in capsys.readouterr().err and not (tmp_path / "u.csv").exists()
    assert main(["detect", str(field_file), "--out", str(tmp_path / "u.csv"), "--rois", str(tmp_path / "r.txt")]) == 2
    assert "--rois" in capsys.readouterr().err
    # a stack: each ROI on its frame (ImageJ stack positions are 1-based), named by its track
    if importlib.util.find_spec("trackpy"):
        zt = tmp_path / "tl.zip"
        assert main(["detect", str(timelapse_file), "--out", str(tmp_path / "tl.csv"), "--rois", str(zt),
                     "--no-progress"]) == 0
        tl = pd.read_csv(tmp_path / "tl.csv")
        rois = roifile.roiread(zt)
        assert [r.position for r in rois] == list(tl["frame"] + 1)
        assert [r.name for r in rois] == [f"p{p:04d}-f{f:04d}" for p, f in zip(tl["particle"], tl["frame"])]
    # analyze: one ROI per measured frame, on the vesicle it followed
    fx, fy = fiji_um(*TRUTH[2][:2])
    za = tmp_path / "a.zip"
    assert main(["analyze", str(field_file), "--out", str(tmp_path / "a.csv"), "--at", f"{fx},{fy}",
                 "--rois", str(za), "--no-progress"]) == 0
    (roi,) = roifile.roiread(za)
    a = pd.read_csv(tmp_path / "a.csv").iloc[0]
    cx, cy = _polygon_centroid(roi.coordinates())
    assert roi.name == "f0000" and np.hypot(cx * PX - a.x, cy * PX - a.y) < 0.02
