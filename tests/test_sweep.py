"""Phase-diagram sweeps: grid parsing, resumability, local pool and a local Dask cluster."""
import numpy as np
import pandas as pd
import pytest

from bisolver.analysis.sweep import SweepSpec, parse_grid, plot_phase_diagram, run_sweep
from bisolver.cli import main


def test_parse_grid():
    np.testing.assert_allclose(parse_grid("2:40:8", "--ca"), np.linspace(2, 40, 8))
    np.testing.assert_allclose(parse_grid("1:100:3:log", "--de"), [1, 10, 100])
    np.testing.assert_allclose(parse_grid("1.5,3", "--de"), [1.5, 3])
    for bad in ("2:40", "a:b:c", "-1:3:4", "5:1:3", "0,1"):
        with pytest.raises(ValueError, match="--ca"):
            parse_grid(bad, "--ca")


def test_resumable_sweep_skips_finished_points(tmp_path):
    out = tmp_path / "phase.csv"
    small = SweepSpec(nu=0.9, Ca=[2.0, 20.0], De=[2.0], model="qs", cycles=3)
    t1 = run_sweep(small, out, workers=1, progress=False)
    assert len(t1) == 2
    full = SweepSpec(nu=0.9, Ca=[2.0, 20.0, 40.0], De=[2.0, 4.0], model="qs", cycles=3)
    t2 = run_sweep(full, out, workers=2, progress=False)
    assert len(t2) == 6                       # 2 kept + 4 new, none run twice
    assert not t2.duplicated(["Ca", "De"]).any()
    # low Ca/De pulsates, high Ca/De reorients fully (the theory's regimes)
    r = t2.set_index(["Ca", "De"])["regime"]
    assert r[(2.0, 4.0)] == "pulsating"
    assert r[(40.0, 2.0)] in ("symmetrical", "reorienting")
    png = plot_phase_diagram(t2, tmp_path / "phase.png")
    assert png.stat().st_size > 5000


def test_sweep_on_a_local_dask_cluster(tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        spec = SweepSpec(nu=0.9, Ca=[1.0, 30.0], De=[3.0], model="qs", cycles=3)
        table = run_sweep(spec, tmp_path / "dask.csv", scheduler=client.scheduler.address, progress=False)
    assert len(table) == 2 and (table["regime"] != "failed").all()
    assert set(table["regime"]) <= {"pulsating", "reorienting", "symmetrical"}


def test_cli_sweep_and_bad_input(tmp_path, capsys):
    out = tmp_path / "p.csv"
    assert main(["sweep", "--nu", "0.9", "--ca", "5,30", "--de", "3", "--model", "qs", "--cycles", "3",
                 "--workers", "1", "--out", str(out), "--no-progress"]) == 0
    assert "sweep: 2 points" in capsys.readouterr().out
    assert pd.read_csv(out).shape[0] == 2
    assert main(["sweep", "--nu", "1.5", "--ca", "5", "--de", "3", "--model", "qs", "--out", str(out)]) == 2
    assert "nu" in capsys.readouterr().err
    assert main(["sweep", "--nu", "0.9", "--ca", "5:1", "--de", "3", "--out", str(out)]) == 2
    assert "--ca" in capsys.readouterr().err
