"""detect_vesicles on a synthetic field of known vesicles and on the real confocal fields."""
from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

import bisolver
import stokestrap
from stokestrap.imaging.detect import detect_field
from stokestrap.imaging.overlay import field_overlay, save_png

PX = 0.24
CAM = replace(stokestrap.Camera(shape=(600, 800), pixel_size_um=PX, sectioning="confocal"),
              membrane_photons_per_um2_s=6e5)
# (x, y, radius) um: an isolated one, a touching pair (1 um apart), a small one, a large one
TRUTH = [(-60.0, -40.0, 9.0), (10.0, 0.0, 12.0), (34.0, 0.0, 11.0), (60.0, 45.0, 5.0), (-40.0, 30.0, 16.0)]


@pytest.fixture(scope="module")
def field():
    v, f = bisolver.icosphere(4)
    v = np.asarray(v)
    vs, fs = [], []
    for k, (x, y, r) in enumerate(TRUTH):
        vs.append(v * r + np.array([x, y, 0.0]))
        fs.append(np.asarray(f) + k * len(v))
    _, mean = stokestrap.render_frame(np.vstack(vs), np.vstack(fs), CAM, rng=0, return_noiseless=True)
    H, W = CAM.shape
    yy, xx = np.indices((H, W))
    col = lambda x: x / PX + (W - 1) / 2          # noqa: E731
    row = lambda y: y / PX + (H - 1) / 2          # noqa: E731
    # a bright lipid aggregate (1.2 um blob) and a tether (thin line) in the background
    mean = mean + 3000.0 * np.exp(-((xx - col(45.0)) ** 2 + (yy - row(-40.0)) ** 2) / (2 * (1.2 / PX) ** 2))
    d = np.abs((yy - row(-60.0)) - 0.3 * (xx - col(-20.0)))
    mean = mean + 1500.0 * np.exp(-d ** 2 / 2.0) * (xx > col(-20.0)) * (xx < col(40.0))
    rng = np.random.default_rng(1)
    return rng.poisson(np.clip(mean, 0, None)).astype(np.uint16)


def test_synthetic_field_finds_every_vesicle(field, tmp_path):
    res = detect_field(field, PX)
    ves = res.vesicles
    assert len(ves) == len(TRUTH)
    for x, y, r in TRUTH:
        d = np.hypot(ves.x_um - x, ves.y_um - y)
        i = int(np.argmin(d))
        pair = abs(y) < 1e-9
        assert d[i] < (0.25 if pair else 0.1)       # the blurred rings of the pair pull each other
        assert abs(ves.radius_um[i] / r - 1) < 0.02
        assert abs(ves.a_um[i] / r - 1) < 0.02
        assert abs(ves.D[i]) < 0.01
    touching = ves.touching.to_numpy()
    assert touching.sum() == 2                      # the pair
    assert ves.in_focus.all() and ves.ok.all()
    assert len(res.aggregates) == 1
    assert abs(res.aggregates.x_um[0] - 45.0) < 0.5 and abs(res.aggregates.y_um[0] + 40.0) < 0.5
    assert res.tether_mask.sum() > 50
    png = save_png(tmp_path / "field.png", field_overlay(field, res, scale=0.5))
    assert png.stat().st_size > 1000


def test_detect_vesicles_table(field):
    t = stokestrap.detect_vesicles(field, pixel_size_um=PX)
    for c in ("x_um", "y_um", "a_um"):
        assert c in t.columns
    assert t.attrs["n_aggregates"] == 1 and t.attrs["pixel_size_um"] == PX


def test_bad_parameters(field):
    with pytest.raises(ValueError, match="pixel_size_um"):
        stokestrap.detect_vesicles(field, pixel_size_um=0)
    with pytest.raises(ValueError, match="min_radius_um"):
        stokestrap.detect_vesicles(field, min_radius_um=10.0, max_radius_um=5.0)
    with pytest.raises(ValueError, match="frame"):
        stokestrap.detect_vesicles(np.zeros((4, 4)))


def _real(real_guv_dir, name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        frames, meta = stokestrap.read_stack(real_guv_dir / name)
    return frames[0], meta.pixel_size_um


@pytest.mark.real_data
@pytest.mark.parametrize("name", ["confocal-field-p1.tif", "confocal-field-p2.tif"])
def test_real_confocal_fields_are_plausible_and_stable(real_guv_dir, name):
    img, px = _real(real_guv_dir, name)
    t = stokestrap.detect_vesicles(img, pixel_size_um=px)
    # the fields hold ~60 whole in-focus GUVs of 10-35 um diameter (counted on the overlays)
    assert 45 <= len(t) <= 75
    assert t.in_focus.mean() > 0.9
    assert t.radius_um.between(1.5, 30).all()
    assert 4.0 < t.radius_um.median() < 17.5
    assert (t.D.abs() < 0.15).mean() > 0.9          # resting GUVs are nearly round
    assert t.touching.sum() >= 10
    # stable: the same frame shifted by a few pixels gives the same vesicles
    t2 = stokestrap.detect_vesicles(np.roll(img, (3, -5), axis=(0, 1))[8:-8, 8:-8], pixel_size_um=px)
    assert abs(len(t2) - len(t)) <= 3
    H, W = img.shape
    inner = t[(t.x_px > 40) & (t.x_px < W - 40) & (t.y_px > 40) & (t.y_px < H - 40)]
    moved = [np.hypot(t2.x_px - (r.x_px - 5 - 8), t2.y_px - (r.y_px + 3 - 8)).min() for r in inner.itertuples()]
    assert np.mean(np.array(moved) < 0.5) >= 0.9     # the same rings, to subpixel precision


@pytest.mark.real_data
def test_real_phase_separated_field(real_guv_dir):
    img, px = _real(real_guv_dir, "phase-separated-field.ome.tif")
    t = stokestrap.detect_vesicles(img, pixel_size_um=px)
    assert 6 <= len(t) <= 20
    assert t.radius_um.between(2.0, 30.0).all()


def test_detector_settings_change_the_result(field):
    """Each threshold is live: defaults give the default result, and moving one changes it."""
    from stokestrap.imaging.detect import DetectorSettings
    base = detect_field(field, PX)
    same = detect_field(field, PX, settings=DetectorSettings())
    assert base.vesicles.equals(same.vesicles)
    assert base.vesicles.touching.sum() == 2 and len(base.aggregates) == 1 and base.tether_mask.any()
    near = detect_field(field, PX, settings=DetectorSettings(touching_gap_um=0.2))   # the pair is 1 um apart
    assert near.vesicles.touching.sum() == 0 and len(near.vesicles) == len(base.vesicles)
    fat = detect_field(field, PX, settings=DetectorSettings(aggregate_min_inscribed_um=3.0))
    assert len(fat.aggregates) == 0
    long_only = detect_field(field, PX, settings=DetectorSettings(tether_min_length_um=200.0))
    assert not long_only.tether_mask.any()
    strict = stokestrap.detect_vesicles(field, PX, settings=DetectorSettings(ok_min_coverage=1.01,
                                                                             in_focus_min_contrast=5.0))
    assert base.vesicles.ok.all() and base.vesicles.in_focus.all()
    assert len(strict) == len(base.vesicles) and not strict.ok.any() and not strict.in_focus.any()


def test_settings_are_documented_with_their_defaults():
    """docs/imaging.md lists every DetectorSettings and MeasureSettings field with its default."""
    from dataclasses import fields
    from pathlib import Path
    from stokestrap.imaging.detect import DetectorSettings
    from stokestrap.imaging.measure import MeasureSettings
    doc = (Path(__file__).resolve().parents[1] / "docs" / "imaging.md").read_text()
    for cls in (DetectorSettings, MeasureSettings):
        for f in fields(cls):
            rows = [line for line in doc.splitlines() if f"| `{f.name}` | " in line]
            assert rows, f"{cls.__name__}.{f.name} is not in docs/imaging.md"
            cell = rows[0 if cls is MeasureSettings else -1].split(f"| `{f.name}` | ")[1].split(" |")[0]
            assert float(cell) == f.default, (cls.__name__, f.name, cell, f.default)
