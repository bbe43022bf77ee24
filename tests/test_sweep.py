"""Phase-diagram sweeps: grid parsing, resumability, local pool and a local Dask cluster."""
import numpy as np
import pandas as pd
import pytest

from bisolver.analysis.sweep import SweepSpec, parse_grid, plot_phase_diagram, run_sweep
from bisolver.commands.cli import main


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
    fig = plot_phase_diagram(t2, tmp_path / "phase.png")
    assert (tmp_path / "phase.png").stat().st_size > 5000
    assert fig.axes[0].get_xlabel() == "De" and len(fig.axes[0].collections) >= 2   # the figure comes back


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


def test_tolerance_and_settling_are_part_of_a_point(tmp_path):
    a = SweepSpec(nu=0.8, Ca=[3.0], De=[1.0]).points[0]
    b = SweepSpec(nu=0.8, Ca=[3.0], De=[1.0], tol=2.5e-5).points[0]
    c = SweepSpec(nu=0.8, Ca=[3.0], De=[1.0], settle_blocks=3).points[0]
    assert len({a.key(), b.key(), c.key()}) == 3 and b.tol == 2.5e-5 and c.settle_blocks == 3
    for bad, match in (({"tol": 0.0}, "tol"), ({"settle_blocks": -1}, "settle_blocks"),
                       ({"settle_blocks": 2, "model": "qs"}, "BI model")):
        with pytest.raises(ValueError, match=match):
            SweepSpec(nu=0.8, Ca=[3.0], De=[1.0], **bad)


def test_a_table_from_before_the_tol_column_is_upgraded_and_resumed(tmp_path):
    """Rows written without tol/settle_blocks keep their meaning (default tol, no settling)."""
    out = tmp_path / "old.csv"
    spec = SweepSpec(nu=0.9, Ca=[2.0, 20.0], De=[2.0], model="qs", cycles=3)
    run_sweep(spec, out, workers=1, progress=False)
    old = pd.read_csv(out).drop(columns=["tol", "settle_blocks"])
    old.to_csv(out, index=False)
    table = run_sweep(SweepSpec(nu=0.9, Ca=[2.0, 20.0, 40.0], De=[2.0], model="qs", cycles=3), out, workers=1,
                      progress=False)
    assert len(table) == 3 and list(table.columns[:9]) == ["nu", "lam", "Ca", "De", "model", "level", "cycles", "tol",
                                                          "settle_blocks"]
    assert (table["tol"] == 2e-4).all() and (table["settle_blocks"] == 0).all()
    (tmp_path / "other.csv").write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not a sweep table"):
        run_sweep(spec, tmp_path / "other.csv", workers=1, progress=False)


def test_cli_sweep_rejects_bad_tolerance_and_settle_options(tmp_path, capsys):
    out = tmp_path / "p.csv"
    assert main(["sweep", "--nu", "0.9", "--ca", "5", "--de", "3", "--tol", "-1", "--out", str(out)]) == 2
    assert "tol" in capsys.readouterr().err
    assert main(["sweep", "--nu", "0.9", "--ca", "5", "--de", "3", "--model", "qs", "--settle-blocks", "2",
                 "--out", str(out)]) == 2
    assert "settle_blocks" in capsys.readouterr().err


def test_bi_point_settles_with_its_tolerance(monkeypatch):
    """run_point's wiring: the run from rest and the settle blocks get the point's tol, the
    regime is read on the last block, and an unsettled point is not reported converged."""
    import types

    import bisolver
    from bisolver.analysis import settle as settle_mod
    from bisolver.analysis.sweep import SweepPoint, run_point

    seen = {}
    shape = bisolver.make_vesicle(0.9, level=1, relax=False)

    def fake_traj(t_end, De):
        t = np.linspace(0.0, t_end, 4001)
        return types.SimpleNamespace(t=t, D=0.4 * np.sin(2 * np.pi * De * t), attrs={"De": De},
                                     final_vertices=shape.vertices)

    def fake_simulate(v, flow, lam=1.0, t_end=1.0, tol=None, **kw):
        seen["simulate_tol"] = tol
        return fake_traj(t_end, flow.De)

    def fake_settle(ves, flow, lam, block_cycles, max_blocks, tol=None, **kw):
        seen.update(settle_tol=tol, max_blocks=max_blocks, block_cycles=block_cycles)
        return settle_mod.SettleReport(ves.vertices, fake_traj(block_cycles / flow.De, flow.De), False, 15.0)

    monkeypatch.setattr(bisolver, "simulate", fake_simulate)
    monkeypatch.setattr(bisolver, "make_vesicle", lambda *a, **k: shape)   # no relaxation: not under test
    monkeypatch.setattr(settle_mod, "settle_limit_cycle", fake_settle)
    row = run_point(SweepPoint(0.9, 1.0, 3.0, 2.0, "bi", 1, 4.0, tol=3e-5, settle_blocks=3))
    assert row["error"] == "" and row["regime"] == "symmetrical"
    assert seen == {"simulate_tol": 3e-5, "settle_tol": 3e-5, "max_blocks": 3, "block_cycles": 5}
    assert row["converged"] is False and row["cycles_run"] == 4.0 + 15.0
