"""The napari plugin: the reader's layers and the widget's Shapes layer without a window (napari
layers need no Qt), the npe2 manifest, and in a real headless viewer (Xvfb) the dock widget run
on an opened file, checked on its screenshot."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tifffile

import stokestrap
from stokestrap.cli import main
from stokestrap.napari_plugin import napari_get_reader, read_layers, vesicle_shapes

from test_detect_cli import CAM, PX, TRUTH, fiji_um, render_field

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def field(tmp_path_factory):
    img = render_field(TRUTH)
    p = tmp_path_factory.mktemp("napari") / "field.tif"
    tifffile.imwrite(p, img, imagej=True, resolution=(1 / PX, 1 / PX), metadata={"unit": "um"})
    return p, img


def _centroid_rc(poly):
    """(row, col) area centroid of a closed polygon given as (n, 2) row, col."""
    y, x = poly[:, 0], poly[:, 1]
    cr = x * np.roll(y, -1) - np.roll(x, -1) * y
    A = cr.sum() / 2
    return ((y + np.roll(y, -1)) * cr).sum() / (6 * A), ((x + np.roll(x, -1)) * cr).sum() / (6 * A)


def test_reader_claims_our_files_only(field, tmp_path):
    p, img = field
    assert napari_get_reader(str(p)) is read_layers and napari_get_reader([str(p)]) is read_layers
    assert napari_get_reader(str(tmp_path / "notes.txt")) is None
    import h5py
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as h:
        h["x"] = np.arange(3)
    assert napari_get_reader(str(other)) is None
    ((data, kw, kind),) = read_layers(p)
    assert kind == "image" and np.array_equal(data, img) and kw["scale"] == pytest.approx((PX, PX))


def test_widget_shapes_lie_on_the_rings_with_the_measurements(field):
    _, img = field
    polys, kw, kind = vesicle_shapes(img, PX, "detect")
    assert kind == "shapes" and kw["shape_type"] == "polygon" and len(polys) == len(TRUTH)
    feats = kw["features"]
    ref = stokestrap.detect_stack(img, PX)
    assert np.array_equal(feats["x"].to_numpy(), ref["x"].to_numpy())
    for poly, row in zip(polys, feats.itertuples()):
        r, c = _centroid_rc(poly)                       # pixel coordinates, as napari's image layer
        assert abs(c - row.x_px) < 0.05 and abs(r - row.y_px) < 0.05
        assert abs(np.hypot(poly[:, 0] - r, poly[:, 1] - c).mean() * PX / row.radius_um - 1) < 0.01
    for x, y, _ in TRUTH:
        fx, fy = fiji_um(x, y)
        assert np.hypot(feats.x - fx, feats.y - fy).min() < 0.3
    # analyze: the one vesicle chosen, on a stack of frames (polygons carry their frame)
    stack = np.stack([img, img])
    fx, fy = fiji_um(*TRUTH[2][:2])
    polys, kw, _ = vesicle_shapes(stack, PX, "analyze", at_um=(fx, fy))
    assert len(polys) == 2 and [p[0, 0] for p in polys] == [0.0, 1.0] and kw["scale"] == (1.0, PX, PX)
    assert np.allclose(kw["features"]["a_um"], TRUTH[2][2], rtol=0.02)
    with pytest.raises(ValueError, match="pixel_size_um"):
        vesicle_shapes(img, 0.0)
    with pytest.raises(ValueError, match="image"):
        vesicle_shapes(np.zeros((2, 2, 16, 16)), PX)


def test_reader_of_our_hdf5_files(field, tmp_path):
    p, _ = field
    out = tmp_path / "t.h5"
    assert main(["detect", str(p), "--out", str(out), "--no-progress"]) == 0
    ((pts, kw, kind),) = read_layers(out)
    t = stokestrap.detect_stack(p)
    assert kind == "points" and pts.shape == (len(t), 2)
    assert np.allclose(pts, t[["y_px", "x_px"]].to_numpy()) and kw["scale"] == pytest.approx((PX, PX))
    assert np.allclose(kw["features"]["D"], t["D"]) and list(kw["features"]["flags"]) == list(t["flags"])
    # a bisolver run: every snapshot, snapshot k at coordinate k of the first axis
    import bisolver
    run = ROOT / "data" / "runs" / "symmetrical.h5"
    ((surf, kw, kind),) = read_layers(run)
    V, F, values = surf
    traj = bisolver.Trajectory.from_hdf5(run)
    n = len(traj.shape_vertices)
    assert kind == "surface" and V.shape[1] == 4 and np.array_equal(np.unique(V[:, 0]), np.arange(n))
    assert F.max() == len(V) - 1 and np.allclose(V[V[:, 0] == n - 1, 1:][:, ::-1], traj.shape_vertices[-1])
    # an experiment record with its frames
    d = tomllib.loads((ROOT / "data" / "scenes" / "quasi_spherical_imaging.toml").read_text())
    d["protocol"].update(cycles=0.25, equilibration_s=0.1)
    d["imaging"].update(camera={"shape": [96, 96], "pixel_size_um": 0.2}, save_frames=True, frame_every=4)
    rec = tmp_path / "exp.h5"
    stokestrap.run_experiment(stokestrap.Scene.from_dict(d), out=rec)
    ((frames, kw, kind),) = read_layers(rec)
    assert kind == "image" and frames.ndim == 3 and frames.shape[1:] == (96, 96)
    assert kw["scale"] == pytest.approx((1.0, 0.2, 0.2))


def test_manifest_and_napari_layers():
    napari = pytest.importorskip("napari")
    npe2 = pytest.importorskip("npe2")
    mf = npe2.PluginManifest.from_file(ROOT / "stokestrap" / "napari.yaml")
    assert {c.python_name for c in mf.contributions.commands} == {
        "stokestrap.napari_plugin:napari_get_reader", "stokestrap.napari_plugin:vesicle_widget"}
    pm = npe2.PluginManager.instance()
    pm.discover()
    assert "stokestrap" in pm.iter_manifests().__class__.__name__ or pm.get_manifest("stokestrap").name == "stokestrap"
    from stokestrap.napari_plugin import Mode, vesicle_widget
    img = napari.layers.Image(render_field(TRUTH), scale=(PX, PX), name="f")
    shapes = napari.layers.Layer.create(*vesicle_widget(img, Mode.detect, 0.0))
    assert isinstance(shapes, napari.layers.Shapes) and len(shapes.data) == len(TRUTH)
    assert {"x", "y", "D", "nu", "a_um", "flags"} <= set(shapes.features.columns)
    assert tuple(shapes.scale) == pytest.approx((PX, PX))
    with pytest.raises(ValueError, match="pixel_size_um"):
        vesicle_widget(napari.layers.Image(np.zeros((64, 64))), Mode.detect, 0.0)


GUI_SCRIPT = textwrap.dedent("""
    import sys, warnings
    warnings.simplefilter("ignore")
    import numpy as np, napari, imageio
    path, shot = sys.argv[1], sys.argv[2]
    v = napari.Viewer(show=False)
    (layer,) = v.open(path, plugin="stokestrap")
    widget, dock = v.window.add_plugin_dock_widget("stokestrap", "Vesicles (detect / analyze)")
    dock.image.value = layer
    dock()                                  # the Run button
    shapes = v.layers[-1]
    print("LAYERS", [type(x).__name__ for x in v.layers], len(shapes.data), list(shapes.features.columns)[:6])
    v.window._qt_window.resize(1200, 800)
    from qtpy.QtWidgets import QApplication
    QApplication.processEvents()
    v.reset_view()
    imageio.imwrite(shot, v.screenshot(canvas_only=False, flash=False))   # the whole window: canvas, layers, widget
    v.close()
""")


def _display_command() -> list[str] | None:
    """How to run a napari window here: the display there is, or Xvfb; None: neither."""
    if os.environ.get("DISPLAY"):
        return []
    if shutil.which("xvfb-run"):
        return ["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24"]
    return None


def test_dock_widget_in_a_headless_viewer(field, tmp_path):
    pytest.importorskip("napari")
    pytest.importorskip("PyQt5")
    prefix = _display_command()
    if prefix is None:
        pytest.skip("no display and no xvfb-run: napari's canvas needs OpenGL (apt-get install xvfb)")
    p, _ = field
    shot = tmp_path / "napari.png"
    script = tmp_path / "gui.py"
    script.write_text(GUI_SCRIPT)
    env = {k: v for k, v in os.environ.items() if k != "QT_QPA_PLATFORM"} if prefix else dict(os.environ)
    r = subprocess.run([*prefix, sys.executable, str(script), str(p), str(shot)], capture_output=True, text=True,
                       timeout=240, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    line = next(s for s in r.stdout.splitlines() if s.startswith("LAYERS"))
    assert "['Image', 'Shapes']" in line and f" {len(TRUTH)} " in line
    import imageio.v3 as iio
    img = iio.imread(shot)[..., :3].astype(int)
    green = (img[..., 1] > 150) & (img[..., 0] < 100) & (img[..., 2] < 100)     # the lime contours
    assert green.mean() > 0.001, green.mean()
    assert img[..., :3].std() > 20                                 # a rendered window, not a blank one
    if os.environ.get("STOKESTRAP_KEEP_SCREENSHOT"):
        shutil.copy(shot, os.environ["STOKESTRAP_KEEP_SCREENSHOT"])
