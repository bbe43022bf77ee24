"""Microscopy formats through bioio (the optional extra [formats]): .czi written here by
pylibCZIrw, OME-TIFF through bioio-ome-tiff, and the refusals without the extra. TIFF stays
with tifffile (tests/test_stack.py)."""
from __future__ import annotations

import builtins
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
import tifffile

import stokestrap
from stokestrap.cli import main
from stokestrap.imaging.stack import StackError, read_stack

PX = 0.24


def _field_frames(n=3):
    """n frames of one rendered vesicle drifting in x (a sphere of 6 um)."""
    import bisolver
    v, f = bisolver.icosphere(3)
    cam = replace(stokestrap.Camera(shape=(128, 160), pixel_size_um=PX, sectioning="confocal"),
                  membrane_photons_per_um2_s=6e5)
    return np.stack([stokestrap.render_frame(np.asarray(v) * 6.0 + [1.0 * k, 0.0, 0.0], f, cam, rng=k)
                     for k in range(n)])


@pytest.fixture(scope="module")
def frames():
    return _field_frames()


@pytest.fixture(scope="module")
def czi_file(tmp_path_factory, frames):
    pytest.importorskip("bioio")
    pytest.importorskip("bioio_czi")
    czi = pytest.importorskip("pylibCZIrw.czi")
    p = tmp_path_factory.mktemp("czi") / "field.czi"
    with czi.create_czi(str(p), exist_ok=True) as w:
        for t, fr in enumerate(frames):
            w.write(fr, plane={"T": t, "C": 0, "Z": 0})
            w.write(fr // 2, plane={"T": t, "C": 1, "Z": 0})     # a second channel, half as bright
        w.write_metadata(document_name="stokestrap test", channel_names={0: "rhodamine", 1: "half"},
                         scale_x=PX * 1e-6, scale_y=PX * 1e-6)
    return p


def test_czi_frames_channels_and_pixel_size(czi_file, frames):
    got, meta = read_stack(czi_file)
    assert np.array_equal(got, frames) and meta.pixel_size_um == pytest.approx(PX)
    assert meta.kind.startswith("bioio:") and meta.n_channels == 2 and meta.channel == 0
    half, _ = read_stack(czi_file, channel=1)
    assert np.array_equal(half, frames // 2)
    with pytest.raises(StackError, match="channel: file has 2 channels"):
        read_stack(czi_file, channel=2)


def test_czi_through_analyze_and_detect(czi_file, frames, tmp_path, capsys):
    table = stokestrap.analyze_stack(czi_file)
    ref = stokestrap.analyze_stack(frames, pixel_size_um=PX)
    assert table["ok"].all() and np.allclose(table["x_um"], ref["x_um"]) and np.allclose(table["D"], ref["D"])
    assert np.allclose(np.diff(table["x_um"]), 1.0, atol=0.05)
    out = tmp_path / "d.csv"
    assert main(["detect", str(czi_file), "--out", str(out), "--no-progress", "--no-link"]) == 0
    assert "detect: 3 vesicles in 3 frames" in capsys.readouterr().out
    d = pd.read_csv(out)
    assert np.allclose(d["radius_um"], 6.0, rtol=0.02)


def test_ome_tiff_through_bioio_matches_tifffile(tmp_path, frames):
    pytest.importorskip("bioio")
    pytest.importorskip("bioio_ome_tiff")
    p = tmp_path / "field.ome.tif"
    data = np.stack([frames, frames // 3], axis=1)                  # T, C, Y, X
    tifffile.imwrite(p, data, ome=True, metadata={"axes": "TCYX", "PhysicalSizeX": 0.5,
                                                  "PhysicalSizeXUnit": "µm", "PhysicalSizeY": 0.5})
    a, ma = read_stack(p)                                           # tifffile, by the suffix
    b, mb = read_stack(p, reader="bioio", channel=1)
    assert ma.kind == "ome" and mb.kind == "bioio:bioio_ome_tiff"
    assert np.array_equal(a, frames) and np.array_equal(b, frames // 3)
    assert ma.pixel_size_um == mb.pixel_size_um == pytest.approx(0.5)
    # nm in the metadata is converted too
    q = tmp_path / "nm.ome.tif"
    tifffile.imwrite(q, frames, ome=True, metadata={"axes": "TYX", "PhysicalSizeX": 240.0,
                                                    "PhysicalSizeXUnit": "nm", "PhysicalSizeY": 240.0,
                                                    "PhysicalSizeYUnit": "nm"})
    assert read_stack(q, reader="bioio")[1].pixel_size_um == pytest.approx(0.24)


def test_bad_and_unsupported_files_name_the_path(tmp_path):
    pytest.importorskip("bioio")
    for suffix in (".nd2", ".czi", ".lif"):
        bad = tmp_path / f"bad{suffix}"
        bad.write_bytes(b"not a microscopy file" * 10)
        with pytest.raises(StackError, match="^path: "):
            read_stack(bad)
    with pytest.raises(StackError, match="^reader: "):
        read_stack(bad, reader="imageio")


def test_without_the_extra_the_message_names_it(tmp_path, monkeypatch, frames):
    real_import = builtins.__import__

    def no_bioio(name, *a, **k):
        if name == "bioio" or name.startswith(("bioio.", "bioio_")):
            raise ImportError(f"No module named {name!r}")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_bioio)
    f = tmp_path / "x.nd2"
    f.write_bytes(b"\0" * 100)
    with pytest.raises(StackError, match=r"path: reading \.nd2 files needs bioio and bioio-nd2: pip install "
                                         r"'stokestrap\[formats\]'"):
        read_stack(f)
    assert main(["analyze", str(f), "--out", str(tmp_path / "o.csv")]) == 2
    # TIFF needs no extra
    t = tmp_path / "x.tif"
    tifffile.imwrite(t, frames, metadata={"axes": "TYX"})
    assert np.array_equal(read_stack(t)[0], frames)
