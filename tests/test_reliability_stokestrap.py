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


def test_analyze_keeps_frame_numbers_and_times_across_the_gap(tmp_path, capsys):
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
    out = tmp_path / "t.csv"                    # and on the command line: said, and the gap kept
    assert main(["analyze", str(p), "--pixel-size", "0.2", "--out", str(out), "--no-progress"]) == 0
    assert "warning: page 2: damaged IFD" in capsys.readouterr().out
    assert list(pd.read_csv(out)["frame"]) == [0, 1, 2, 3, 4, 5]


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


# ------------------------------------------------------------------------------ command lines

import os  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import h5py  # noqa: E402
import pandas as pd  # noqa: E402

from bisolver.files import HDF5Table, WriteLock  # noqa: E402
from stokestrap.cli import main  # noqa: E402
from stokestrap.experiment.recording import read_experiment  # noqa: E402

TRACER = ('[vesicle]\nmodel = "tracer"\n[protocol]\neps0_per_s = 1.0\nperiod_s = {period}\ncycles = {cycles}\n'
          'equilibration_s = 0.0\n[controller]\ntype = "pi"\n[device]\nregulators = "ideal"\n')
CLI = [sys.executable, "-m", "stokestrap.cli"]


@pytest.fixture(scope="module")
def long_stack(tmp_path_factory):
    """A stack that takes stokestrap analyze a few seconds (one rendered vesicle, re-noised)."""
    import bisolver
    v, f = bisolver.icosphere(3)
    cam = stokestrap.Camera(shape=(96, 96))
    base = stokestrap.render_frame(np.asarray(v) * 4.0, f, cam, rng=0).astype(np.int32)
    rng = np.random.default_rng(1)
    frames = np.clip(base[None] + rng.integers(-20, 20, (2500,) + base.shape), 0, 65535).astype(np.uint16)
    p = tmp_path_factory.mktemp("long") / "long.tif"
    tifffile.imwrite(p, frames, imagej=True, resolution=(1 / 0.16, 1 / 0.16), metadata={"axes": "TYX", "unit": "um"})
    return p


def _scene(tmp_path, period=10.0, cycles=50):
    p = tmp_path / "tracer.toml"
    p.write_text(TRACER.format(period=period, cycles=cycles))
    return p


def _rows(path: Path) -> int:
    try:
        with h5py.File(path, "r", locking=False) as h:
            return int(h.attrs.get("n_rows", 0))
    except (OSError, KeyError):
        return 0


def _wait_for(cond, timeout=90.0):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if cond():
            return True
        time.sleep(0.1)
    return False


def _complete_rows(path: Path, n_min: int) -> dict:
    """The record reread: n_rows rows, every one complete (finite, one control period apart)."""
    rec = read_experiment(path)
    n = int(rec["attrs"]["n_rows"])
    assert n >= n_min and len(rec["t_s"]) == n
    for name in ("t_s", "position_um", "command_pa", "eps_x_per_s"):
        assert np.isfinite(rec[name]).all(), name
    np.testing.assert_allclose(np.diff(rec["t_s"]), 0.030, rtol=1e-9)
    return rec


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_experiment_killed_or_interrupted_keeps_complete_rows(tmp_path, sig):
    out = tmp_path / "e.h5"
    proc = subprocess.Popen(CLI + ["experiment", str(_scene(tmp_path)), "--out", str(out), "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: _rows(out) > 50)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    rec = _complete_rows(out, 50)
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == (130 if sig == signal.SIGINT else 143), err
        assert "Traceback" not in err and len(err.strip().splitlines()) == 1
        assert f"keeps the {rec['attrs']['n_rows']} control period(s)" in err and "--overwrite" in err
        assert "stopped" in rec["attrs"] and not (tmp_path / "e.h5.lock").exists()
    WriteLock(out).acquire().release()          # whatever happened, the file is free again
    assert not (tmp_path / "e.png").exists()    # the figure comes only with a finished run


def test_a_second_experiment_on_the_same_record_is_refused(tmp_path):
    """Defect 1 (experiment side): the second writer named, the first one's record intact."""
    out, scene = tmp_path / "e.h5", _scene(tmp_path, period=2.0, cycles=8)
    first = subprocess.Popen(CLI + ["experiment", str(scene), "--out", str(out), "--no-progress"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: _rows(out) > 5)
        second = subprocess.run(CLI + ["experiment", str(scene), "--out", str(out), "--overwrite", "--no-progress"],
                                capture_output=True, text=True, timeout=120)
        assert second.returncode == 2 and f"pid {first.pid}" in second.stderr, second.stderr
        assert "Traceback" not in second.stderr
        assert first.wait(timeout=120) == 0
    finally:
        first.kill()
    rec = _complete_rows(out, 500)
    assert rec["attrs"]["n_rows"] == round(8 * 2.0 / 0.030) and "metrics" in rec["attrs"]


def test_experiment_outputs_are_checked_before_the_run(tmp_path, capsys):
    scene = _scene(tmp_path, period=2.0, cycles=0.25)
    out = tmp_path / "e.h5"
    out.write_bytes(b"an older record")
    t0 = time.perf_counter()
    assert main(["experiment", str(scene), "--out", str(out), "--no-progress"]) == 2
    assert "--overwrite" in capsys.readouterr().err and out.read_bytes() == b"an older record"
    assert main(["experiment", str(scene), "--out", str(tmp_path / "no" / "e.h5")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["experiment", str(scene), "--out", str(tmp_path / "f.h5"), "--plot", str(scene)]) == 2
    assert "--plot" in capsys.readouterr().err and scene.read_text().startswith("[vesicle]")
    (tmp_path / "f.png").write_bytes(b"old figure")
    assert main(["experiment", str(scene), "--out", str(tmp_path / "f.h5")]) == 2   # its figure beside it exists
    assert "f.png exists" in capsys.readouterr().err and not (tmp_path / "f.h5").exists()
    assert main(["demo", "--out", str(out)]) == 2
    assert time.perf_counter() - t0 < 10                                # no run started
    assert main(["experiment", str(scene), "--out", str(out), "--overwrite", "--no-progress"]) == 0
    assert _rows(out) > 0 and (tmp_path / "e.png").read_bytes()[:4] == b"\x89PNG"


def test_a_numerical_failure_in_the_experiment_exits_3_and_keeps_the_record(tmp_path, monkeypatch, capsys):
    """bisolver.SimulationError inside the loop: exit 3, the rows before it kept (was a traceback)."""
    import bisolver
    from stokestrap.experiment import sensing

    calls = {"n": 0}
    original = sensing.SceneSensor.__call__

    def failing(self, t, vesicle, rng):
        calls["n"] += 1
        if calls["n"] > 40:
            raise bisolver.SimulationError(t, 1e-3, "the mesh folded")
        return original(self, t, vesicle, rng)

    monkeypatch.setattr(sensing.SceneSensor, "__call__", failing)
    out = tmp_path / "e.h5"
    assert main(["experiment", str(_scene(tmp_path, period=2.0, cycles=2)), "--out", str(out), "--no-progress"]) == 3
    err = capsys.readouterr().err
    assert "the mesh folded" in err and "keeps the 40 control period(s)" in err
    rec = _complete_rows(out, 40)
    assert rec["attrs"]["n_rows"] == 40 and "SimulationError" in rec["attrs"]["stopped"]
    assert not (tmp_path / "e.png").exists()


def test_analyze_refuses_to_write_over_its_input(tmp_path, capsys):
    """Defect 7: --out naming the stack (itself, or through a link) replaced the stack by the table."""
    a = _pages(3, 32, 32)
    stack = tmp_path / "stack.h5"               # a TIFF whose name ends in .h5 (tifffile reads the content)
    tifffile.imwrite(stack, a)
    link = tmp_path / "table.csv"
    link.symlink_to(stack)
    before = stack.read_bytes()
    for out in (stack, link):
        assert main(["analyze", str(stack), "--pixel-size", "0.2", "--out", str(out), "--overwrite",
                     "--no-progress"]) == 2
        assert "is the input stack" in capsys.readouterr().err
    assert main(["analyze", str(stack), "--pixel-size", "0.2", "--out", str(tmp_path / "t.csv"), "--overlay",
                 str(tmp_path / "t.csv"), "--no-progress"]) == 2
    assert stack.read_bytes() == before and not (tmp_path / "t.csv").exists()


def test_analyze_does_not_destroy_a_file_another_process_writes(tmp_path, capsys):
    """Defect 1: h5py 'w' truncated an HDF5 file another process was writing."""
    stack = tmp_path / "s.tif"
    tifffile.imwrite(stack, _pages(2, 32, 32))
    out = tmp_path / "busy.h5"
    code = (f"from bisolver.files import HDF5Table\nimport time\nt = HDF5Table({str(out)!r}, {{'x': ()}})\n"
            "for k in range(3):\n    t.append({'x': float(k)})\nt.flush()\nprint('writing', flush=True)\n"
            "time.sleep(30)")
    writer = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert writer.stdout.readline().strip() == "writing"
        assert main(["analyze", str(stack), "--pixel-size", "0.2", "--out", str(out), "--overwrite",
                     "--no-progress"]) == 2
        err = capsys.readouterr().err
        assert "being written by another process" in err and f"pid {writer.pid}" in err
        with h5py.File(out, "r", locking=False) as h:
            assert list(h["x"][:]) == [0.0, 1.0, 2.0] and int(h.attrs["n_rows"]) == 3
    finally:
        writer.kill()
        writer.wait()
    with h5py.File(out, "r") as h:       # (unharmed after its writer died too)
        assert list(h["x"][:]) == [0.0, 1.0, 2.0]


def test_analyze_existing_outputs_and_atomic_replacement(tmp_path, capsys):
    stack = tmp_path / "s.tif"
    tifffile.imwrite(stack, _pages(2, 32, 32))
    for name in ("t.csv", "t.h5"):
        out = tmp_path / name
        out.write_bytes(b"old")
        assert main(["analyze", str(stack), "--pixel-size", "0.2", "--out", str(out), "--no-progress"]) == 2
        assert "--overwrite" in capsys.readouterr().err and out.read_bytes() == b"old"
        assert main(["analyze", str(stack), "--pixel-size", "0.2", "--out", str(out), "--overwrite",
                     "--no-progress"]) == 0
        assert out.read_bytes() != b"old"
    assert list(pd.read_csv(tmp_path / "t.csv")["page"]) == [0, 1]
    with h5py.File(tmp_path / "t.h5") as h:
        assert list(h["table/page"][:]) == [0, 1] and h.attrs["pixel_size_um"] == pytest.approx(0.2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.tif", "t.csv", "t.h5"]   # no partial, no lock


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL])
def test_analyze_interrupted_or_killed_leaves_the_old_output(long_stack, tmp_path, sig):
    out = tmp_path / "t.csv"
    out.write_text("old table\n")
    proc = subprocess.Popen(CLI + ["analyze", str(long_stack), "--out", str(out), "--overwrite", "--no-progress"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: (tmp_path / "t.csv.lock").exists(), 60)    # the work has begun
        time.sleep(0.5)
        assert proc.poll() is None, "the stack was analysed too fast to interrupt"
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert out.read_text() == "old table\n"
    if sig == signal.SIGINT:
        assert proc.returncode == 130 and "Traceback" not in err and len(err.strip().splitlines()) == 1
        assert "nothing was written" in err
        assert sorted(p.name for p in tmp_path.iterdir()) == ["t.csv"]
    else:
        assert not [p for p in tmp_path.iterdir() if "partial" in p.name]
    WriteLock(out).acquire().release()


def test_two_concurrent_analyze_on_one_output(long_stack, tmp_path):
    out = tmp_path / "t.h5"
    argv = CLI + ["analyze", str(long_stack), "--out", str(out), "--no-progress"]
    first = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: (tmp_path / "t.h5.lock").exists(), 60)
        second = subprocess.run(argv + ["--overwrite"], capture_output=True, text=True, timeout=120)
        assert second.returncode == 2 and f"pid {first.pid}" in second.stderr, second.stderr
        assert first.wait(timeout=180) == 0, first.stderr.read()
    finally:
        first.kill()
    with h5py.File(out) as h:
        assert len(h["table/frame"]) == 2500 and int(h.attrs["n_frames"]) == 2500


def test_tune_and_trap_refuse_before_the_work(tmp_path, capsys):
    out = tmp_path / "t.csv"
    out.write_text("old")
    t0 = time.perf_counter()
    assert main(["tune", "--out", str(out), "--no-progress"]) == 2
    assert "--overwrite" in capsys.readouterr().err and out.read_text() == "old"
    assert main(["tune", "--seeds", "1000000000", "--out", str(tmp_path / "u.csv")]) == 2
    assert "--seeds" in capsys.readouterr().err
    latin = tmp_path / "latin1.toml"
    latin.write_bytes(b"[tune]\nseeds = [0] # caf\xe9\n")
    assert main(["tune", str(latin), "--out", str(tmp_path / "u.csv")]) == 2
    assert "not UTF-8" in capsys.readouterr().err
    big = tmp_path / "big.toml"
    big.write_text("[tune]\nhorizons = [" + ", ".join(["5"] * 20000) + "]\n")
    assert main(["tune", str(big), "--out", str(tmp_path / "u.csv")]) == 2
    assert "trap runs" in capsys.readouterr().err
    assert main(["trap", "--seed", "-1"]) == 2
    assert "--seed" in capsys.readouterr().err
    assert main(["trap", "--period", "1e9", "--cycles", "1000"]) == 2
    assert "fit in memory" in capsys.readouterr().err
    assert time.perf_counter() - t0 < 15 and sorted(p.name for p in tmp_path.iterdir()) == ["big.toml", "latin1.toml",
                                                                                          "t.csv"]


def test_scenes_too_large_for_memory_are_refused():
    with pytest.raises(ValueError, match="fit in memory"):
        stokestrap.Scene.from_dict({"protocol": {"eps0_per_s": 1.0, "period_s": 600.0, "cycles": 100}})
    with pytest.raises(ValueError, match="imaging.save_frames"):
        stokestrap.Scene.from_dict({"protocol": {"eps0_per_s": 1.0, "period_s": 60.0, "cycles": 20},
                                    "imaging": {"mode": "rendered", "save_frames": True}})
    with pytest.raises(ValueError, match="vesicle.nu"):
        stokestrap.Scene.from_dict({"vesicle": {"nu": "9" * 1_000_000}})
    try:
        stokestrap.Scene.from_dict({"vesicle": {"nu": "9" * 1_000_000}})
    except ValueError as exc:
        assert len(str(exc)) < 300
