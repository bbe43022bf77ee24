"""Files, damaged stacks and bad input of the stokestrap side (issue 20): a TIFF with a damaged
IFD in the middle, frame numbers across the gap, outputs that are inputs or exist already,
a second writer, interruptions and kills of ``stokestrap experiment`` and ``analyze``,
numerical failures. Each of these lost data, gave a wrong result or a traceback before."""
from __future__ import annotations

import struct
import warnings

import numpy as np
import pytest
import tifffile

import stokestrap


def _pages(n=8, h=32, w=40):
    """n pages whose page index k is readable from the data: page k has mean 100 k + noise."""
    rng = np.random.default_rng(0)
    return (100 * np.arange(n)[:, None, None] + rng.integers(0, 50, (n, h, w))).astype(np.uint16)


def _write_pages(path, a, **kw):
    """One page (and IFD) per frame, written one by one (as acquisition software does)."""
    with tifffile.TiffWriter(path, **kw) as tw:
        for f in a:
            tw.write(f, contiguous=False, resolution=(1e4 / 0.2, 1e4 / 0.2), resolutionunit="CENTIMETER", metadata=None)
    with tifffile.TiffFile(path) as tf:
        return [pg.offset for pg in tf.pages], tf.tiff


def _damage_ifd(path, offset, tiff, how="count"):
    raw = bytearray(path.read_bytes())
    if how == "count":                       # an impossible tag count
        raw[offset:offset + tiff.tagnosize] = b"\xff" * tiff.tagnosize
    else:                                    # the whole IFD overwritten with noise
        n = struct.unpack(tiff.tagnoformat, raw[offset:offset + tiff.tagnosize])[0]
        size = tiff.tagnosize + n * tiff.tagsize + tiff.offsetsize
        raw[offset:offset + size] = np.random.default_rng(1).integers(0, 256, size, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("bigtiff", [False, True])
@pytest.mark.parametrize("how", ["count", "noise"])
def test_a_damaged_ifd_in_the_middle_loses_only_its_page(tmp_path, bigtiff, how):
    """Defects 4 and 5: tifffile stopped at the damaged IFD (pages 4..7 lost without a word),
    and the pages kept were renumbered."""
    a = _pages()
    p = tmp_path / "damaged.tif"
    offsets, tiff = _write_pages(p, a, bigtiff=bigtiff)
    _damage_ifd(p, offsets[3], tiff, how)
    with pytest.warns(RuntimeWarning, match="page 3"):
        frames, meta = stokestrap.read_stack(p)
    assert meta.pages == (0, 1, 2, 4, 5, 6, 7) and meta.frame_numbers == meta.pages
    assert meta.missing_frames == (3,) and meta.missing_pages == (3,)
    assert [int(f.mean() // 100) for f in frames] == list(meta.pages)      # each frame is its own page
    for k, f in zip(meta.pages, frames):
        np.testing.assert_array_equal(f, a[k])
    assert any("damaged IFD" in w and "page 3" in w for w in meta.warnings)
    assert any("frames 3 could not be read" in w for w in meta.warnings)
    assert meta.pixel_size_um == pytest.approx(0.2)


def test_two_damaged_ifds_and_a_broken_link(tmp_path):
    a = _pages(10)
    p = tmp_path / "d.tif"
    offsets, tiff = _write_pages(p, a)
    for k in (3, 4):
        _damage_ifd(p, offsets[k], tiff)
    with pytest.warns(RuntimeWarning):
        frames, meta = stokestrap.read_stack(p)
    assert meta.pages == (0, 1, 2, 5, 6, 7, 8, 9) and meta.missing_frames == (3, 4)
    assert [int(f.mean() // 100) for f in frames] == list(meta.pages)
    offsets, tiff = _write_pages(p, a)      # page 5's link to page 6 broken: nothing is lost
    raw = bytearray(p.read_bytes())
    n = struct.unpack(tiff.tagnoformat, raw[offsets[5]:offsets[5] + 2])[0]
    link = offsets[5] + 2 + 12 * n
    raw[link:link + 4] = b"\xff\xff\xff\xff"
    p.write_bytes(bytes(raw))
    with pytest.warns(RuntimeWarning, match="link"):
        frames, meta = stokestrap.read_stack(p)
    assert meta.pages == tuple(range(10)) and meta.missing_frames == ()
    np.testing.assert_array_equal(frames, a)


def test_analyze_keeps_frame_numbers_and_times_across_the_gap(tmp_path):
    """Defect 5: the frame after a skipped page got the skipped page's number and time."""
    from stokestrap.imaging import analyze as an
    a = _pages(6, 64, 64)
    p = tmp_path / "d.tif"
    with tifffile.TiffWriter(p) as tw:   # ImageJ's description (0.5 s apart), each page on its own
        for k, f in enumerate(a):
            tw.write(f, contiguous=False, metadata=None,
                     description="ImageJ=1.54f\nimages=6\nframes=6\nfinterval=0.5\n" if k == 0 else None)
    with tifffile.TiffFile(p) as tf:
        offsets, tiff = [pg.offset for pg in tf.pages], tf.tiff
    _damage_ifd(p, offsets[2], tiff)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        frames, meta = stokestrap.read_stack(p)
        table = an.analyze_stack(p, pixel_size_um=0.2)
    assert meta.pages == (0, 1, 3, 4, 5)
    assert list(table["frame"]) == [0, 1, 2, 3, 4, 5] and list(table["page"]) == [0, 1, 2, 3, 4, 5]
    assert table.loc[2, "flags"] == "unreadable_page" and not table.loc[2, "ok"]
    assert list(table["t_s"]) == [0.0, 0.5, 1.0, 1.5, 2.0, 2.5]
    assert table.attrs["missing_frames"] == [2]


def test_an_undamaged_file_has_pages_in_file_order(tmp_path):
    a = _pages(6).reshape(3, 2, 32, 40)             # T, C
    p = tmp_path / "tc.tif"
    tifffile.imwrite(p, a, imagej=True, metadata={"axes": "TCYX"})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        frames, meta = stokestrap.read_stack(p, channel=1)
    assert meta.pages == (1, 3, 5) and meta.frame_numbers == (0, 1, 2) and meta.missing_frames == ()
    assert [int(f.mean() // 100) for f in frames] == [1, 3, 5]


def test_a_tzyx_stack_says_it_was_flattened(tmp_path):
    p = tmp_path / "tz.tif"
    tifffile.imwrite(p, _pages(12).reshape(3, 4, 32, 40), imagej=True,
                     metadata={"axes": "TZYX", "finterval": 0.1})
    with pytest.warns(RuntimeWarning, match="flattened"):
        frames, meta = stokestrap.read_stack(p)
    assert frames.shape == (12, 32, 40) and meta.flattened == "TZ"
    assert any("T=3 x Z=4" in w for w in meta.warnings)
