"""bisolver plot on a synthetic trajectory file; rheology helpers."""
import numpy as np
import pytest

import bisolver
from bisolver.analysis.rheology import rigid_sphere_normal_stresses, trouton_ratio
from bisolver.commands.cli import main
from bisolver.dynamics.trajectory import Trajectory


def _synthetic(path, De=2.0, cycles=3):
    v, f = bisolver.icosphere(2)
    tr = Trajectory.empty({"nu": 0.9, "Ca": 10.0, "De": De, "lam": 1.0, "level": 2}, f)
    for t in np.linspace(0, cycles / De, 200):
        s = np.sin(2 * np.pi * De * t)
        vv = v * np.array([1 - 0.2 * s, 1 + 0.2 * s, 1.0])
        S = np.diag([-5 * s, 5 * s, 0.0])
        tr.append(t, vertices=vv, S=S, Ca_x=-10 * s)
        tr.add_shape(t, vv)
    tr.to_hdf5(path)
    return tr


def test_plot_command_writes_figures(tmp_path, capsys):
    h5 = tmp_path / "run.h5"
    _synthetic(h5)
    assert main(["plot", str(h5), "--out", str(tmp_path / "run.png"), "--snapshots", str(tmp_path / "s.png")]) == 0
    assert (tmp_path / "run.png").stat().st_size > 20000
    assert (tmp_path / "s.png").stat().st_size > 5000
    assert "plot: 200 rows" in capsys.readouterr().out


def test_plot_bad_input(tmp_path, capsys):
    assert main(["plot", str(tmp_path / "nope.h5")]) == 2
    assert "path" in capsys.readouterr().err
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    assert main(["plot", str(bad)]) == 2


def test_rheology_helpers():
    N1, N2 = rigid_sphere_normal_stresses(np.array([-2.0, 4.0]), 4.0)
    np.testing.assert_allclose(N1, [-5.0, 10.0])
    np.testing.assert_allclose(N2, [2.5, -5.0])
    assert trouton_ratio(0.0, 0.1) == pytest.approx(4.0)
    assert trouton_ratio(10.0, 0.01) == pytest.approx(4.1)
    with pytest.raises(ValueError, match="phi"):
        trouton_ratio(1.0, 1.5)
