"""read_stack: TIFF flavours with their pixel sizes, damaged and bad files."""
from __future__ import annotations

import numpy as np
import pytest
import tifffile

import stokestrap


def _data(n=3, h=32, w=40, dtype=np.uint16):
    rng = np.random.default_rng(0)
    return rng.integers(0, 4000, (n, h, w)).astype(dtype)


def test_single_page_with_resolution_in_cm(tmp_path):
    a = _data(1)[0]
    p = tmp_path / "one.tif"
    tifffile.imwrite(p, a, resolution=(1e4 / 0.25, 1e4 / 0.25), resolutionunit="CENTIMETER")
    frames, meta = stokestrap.read_stack(p)
    assert frames.shape == (1, 32, 40) and np.array_equal(frames[0], a)
    assert meta.pixel_size_um == pytest.approx(0.25)
    assert meta.warnings == []


def test_multi_page_without_resolution_warns(tmp_path):
    a = _data(4)
    p = tmp_path / "multi.tif"
    with tifffile.TiffWriter(p) as tw:
        for f in a:
            tw.write(f)
    with pytest.warns(RuntimeWarning, match="pixel size"):
        frames, meta = stokestrap.read_stack(p)
    assert frames.shape == (4, 32, 40) and np.array_equal(frames, a)
    assert meta.pixel_size_um is None and any("pixel size" in w for w in meta.warnings)


def test_imagej_hyperstack_channel_and_frames(tmp_path):
    a = _data(6).reshape(3, 2, 32, 40)            # T, C, Y, X
    p = tmp_path / "hyper.tif"
    tifffile.imwrite(p, a, imagej=True, resolution=(1 / 0.16, 1 / 0.16),
                     metadata={"axes": "TCYX", "unit": "um", "finterval": 0.03})
    frames, meta = stokestrap.read_stack(p)
    assert frames.shape == (3, 32, 40) and np.array_equal(frames, a[:, 0])
    assert meta.pixel_size_um == pytest.approx(0.16, rel=1e-6)
    assert meta.kind == "imagej" and meta.n_channels == 2 and meta.channel == 0
    assert meta.frame_interval_s == pytest.approx(0.03)
    f1, _ = stokestrap.read_stack(p, channel=1)
    assert np.array_equal(f1, a[:, 1])
    with pytest.raises(ValueError, match="channel"):
        stokestrap.read_stack(p, channel=2)


def test_ome_tiff_pixel_size_with_unit(tmp_path):
    a = _data(4).reshape(2, 2, 32, 40)            # C, Z, Y, X
    p = tmp_path / "x.ome.tif"
    tifffile.imwrite(p, a, ome=True, metadata={"axes": "CZYX", "PhysicalSizeX": 320.0,
                                               "PhysicalSizeXUnit": "nm"})
    frames, meta = stokestrap.read_stack(p)
    assert meta.kind == "ome"
    assert meta.pixel_size_um == pytest.approx(0.32)
    assert frames.shape == (2, 32, 40) and np.array_equal(frames, a[0])


def test_truncated_file_reads_what_it_can(tmp_path):
    a = _data(5, 64, 64)
    p = tmp_path / "trunc.tif"
    with tifffile.TiffWriter(p) as tw:
        for f in a:
            tw.write(f, resolution=(1 / 0.2, 1 / 0.2), resolutionunit="NONE", metadata=None)
    raw = p.read_bytes()
    # cut inside the last image's data (the IFDs precede it in tifffile's layout)
    (tmp_path / "cut.tif").write_bytes(raw[: len(raw) - 64 * 64])
    with pytest.warns(RuntimeWarning):
        frames, meta = stokestrap.read_stack(tmp_path / "cut.tif")
    assert 1 <= frames.shape[0] <= 5
    assert np.array_equal(frames[0], a[0])
    assert meta.warnings


@pytest.mark.parametrize("content,match", [(b"", "empty"), (b"hello, not an image\n" * 20, "TIFF"),
                                           (b"II*\x00\x08\x00\x00\x00\xff\xff", "TIFF")])
def test_bad_files_give_clear_errors(tmp_path, content, match):
    p = tmp_path / "bad.tif"
    p.write_bytes(content)
    with pytest.raises(ValueError, match=match) as exc:
        stokestrap.read_stack(p)
    assert str(exc.value).startswith("path:")


def test_missing_file_and_wrong_dimensions(tmp_path):
    with pytest.raises(ValueError, match="path: no such file"):
        stokestrap.read_stack(tmp_path / "nope.tif")
    p = tmp_path / "line.tif"
    tifffile.imwrite(p, np.zeros((1, 300), np.uint8))
    with pytest.raises(ValueError, match="wrong dimensions"):
        stokestrap.read_stack(p)


@pytest.mark.real_data
@pytest.mark.parametrize("name", ["confocal-field-p1.tif", "confocal-field-p2.tif"])
def test_damaged_imagej_files_give_channel_zero(real_guv_dir, name):
    with pytest.warns(RuntimeWarning):
        frames, meta = stokestrap.read_stack(real_guv_dir / name)
    assert frames.shape == (1, 1024, 1024) and frames.dtype == np.uint8
    assert meta.pixel_size_um == pytest.approx(1 / 4.158, rel=1e-4)
    assert meta.channel == 0 and meta.n_channels == 2
    assert any("series reader failed" in w for w in meta.warnings)
    assert 5 < frames.mean() < 250          # a real image, not zeros or garbage-filled
    with pytest.raises(ValueError, match="no readable"):   # channel 1's IFD is the damaged one
        with pytest.warns(RuntimeWarning):
            stokestrap.read_stack(real_guv_dir / name, channel=1)


@pytest.mark.real_data
def test_ome_field(real_guv_dir):
    frames, meta = stokestrap.read_stack(real_guv_dir / "phase-separated-field.ome.tif")
    assert frames.shape == (1, 1024, 1024)
    assert meta.pixel_size_um == pytest.approx(0.5681818, rel=1e-6)
    assert meta.kind == "ome" and meta.n_channels == 2 and meta.warnings == []
