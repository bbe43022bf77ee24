"""``bisolver shape``: builds, relaxes, describes, writes a readable mesh; bad input exits 2."""
from __future__ import annotations

import numpy as np
import pytest

from bisolver.commands.cli import main


def test_shape_writes_vtk_and_prints_summary(tmp_path, capsys):
    import meshio

    out = tmp_path / "vesicle.vtk"
    rc = main(["shape", "--nu", "0.8", "--level", "2", "--out", str(out), "--quiet"])
    assert rc == 0
    text = capsys.readouterr().out
    for word in ("area", "volume", "nu", "lx, ly, lz", "D", "W/8pi", "min angle", "relaxation"):
        assert word in text
    last = text.strip().splitlines()[-1]
    assert last.startswith("shape: prolate nu=0.8000")
    m = meshio.read(out)
    assert m.points.shape == (162, 3) and m.cells_dict["triangle"].shape == (320, 3)
    assert "H" in m.point_data
    # the written mesh has the stated area and reduced volume
    from bisolver.surface.vesicle import Vesicle

    v = Vesicle(m.points, m.cells_dict["triangle"])
    assert abs(v.area - 4 * np.pi) < 1e-8 and abs(v.reduced_volume - 0.8) < 1e-8


@pytest.mark.parametrize("suffix", [".ply", ".obj", ".vtu"])
def test_other_formats(tmp_path, suffix):
    import meshio

    out = tmp_path / f"s{suffix}"
    assert main(["shape", "--nu", "1", "--shape", "sphere", "--level", "1", "--out", str(out), "--quiet"]) == 0
    assert meshio.read(out).points.shape == (42, 3)


@pytest.mark.parametrize("argv, word", [
    (["--nu", "1.5"], "nu"), (["--nu", "0"], "nu"), (["--nu", "0.8", "--shape", "cube"], "shape"),
    (["--nu", "0.9", "--shape", "sphere"], "nu"), (["--nu", "0.8", "--level", "-1"], "level"),
    (["--nu", "0.8", "--out", "x.stl"], "out"), (["--nu", "0.8", "--tol", "0"], "tol"),
])
def test_bad_input_exit_2(argv, word, capsys):
    assert main(["shape", "--quiet", "--no-relax"] + argv) == 2
    assert word in capsys.readouterr().err
