"""stokestrap tune / stokestrap trap command lines."""
from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from stokestrap.cli import main
from stokestrap.tuning import COLUMNS, TuneConfig

REPO = Path(__file__).resolve().parents[1]

SMALL = """
[trap]
period_s = 2.0
eps0_per_s = 2.5
cycles = 0.5
[mpc]
horizon = 5
[tune]
horizons = [5, 8]
w_eps = []
w_dU = []
control_periods_s = [0.03]
regulators = ["ideal"]
latencies_s = [0.045]
pi_gains = [[6.0, 6.0]]
pi_leads_s = [0.056]
seeds = [0]
"""


def test_tune_writes_table_and_plot(tmp_path, capsys):
    cfg = tmp_path / "t.toml"
    cfg.write_text(SMALL)
    out = tmp_path / "res" / "tuning.csv"
    assert main(["tune", str(cfg), "--out", str(out), "--no-progress"]) == 2   # a missing folder is an error
    assert "does not exist" in capsys.readouterr().err
    out.parent.mkdir()
    assert main(["tune", str(cfg), "--out", str(out), "--no-progress"]) == 0
    df = pd.read_csv(out)
    assert list(df.columns) == COLUMNS
    # 3 baselines + 2 horizons + (1 period, 1 latency, 1 regulator) x 2 controllers + 1 PI gain + 1 PI lead
    assert len(df) == 3 + 2 + 2 + 2 + 2 + 1 + 1
    lead = df[df.study == "pi_lead_s"].iloc[0]
    base_pi = df[(df.study == "baseline") & (df.controller == "pi")].iloc[0]
    assert abs(lead.strain_phase_lag_rad) < 0.3 * abs(base_pi.strain_phase_lag_rad)   # preview offsets the delay
    assert set(df.controller) == {"mpc", "pi", "none"}
    base = df[df.study == "baseline"].set_index("controller")
    assert base.loc["mpc", "strain_rate_rel_rms_error"] < base.loc["pi", "strain_rate_rel_rms_error"]
    assert (df.escape_events[df.controller != "none"] == 0).all()
    assert out.with_suffix(".png").stat().st_size > 10_000
    assert "stokestrap tune:" in capsys.readouterr().out.strip().splitlines()[-1]


def test_shipped_default_toml_matches_the_builtin_defaults():
    shipped = TuneConfig.from_toml(REPO / "data" / "tune" / "default.toml")
    builtin = TuneConfig()
    for name in ("horizons", "w_eps", "w_dU", "control_periods_s", "regulators", "latencies_s", "pi_gains",
                 "pi_leads_s", "seeds"):
        assert getattr(shipped, name) == getattr(builtin, name)
    assert shipped.base_trap().eps0_per_s == builtin.base_trap().eps0_per_s
    assert shipped.base_trap().mpc == builtin.base_trap().mpc


@pytest.mark.parametrize("text,name", [
    ("[tune]\nhorizons = [1]\n", "horizon"),
    ("[trap]\nviscosity = 1.0\n", "trap.viscosity"),
    ("[trap]\ncontrol_period_s = 0.5\n", "control_period_s"),
    ("[tune]\nregulators = ['fast']\n", "tune.regulators"),
    ("[tune]\nlatencies_s = [-0.01]\n", "tune.latencies_s"),
    ("[tune]\nspeed = 1\n", "tune.speed"),
    ("[tuning]\n", "tuning"),
    ("[trap]\np_min_pa = 3000.0\np_max_pa = 2000.0\n", "p_max_pa"),
])
def test_tune_bad_config_exits_2_naming_the_parameter(tmp_path, capsys, text, name):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(text)
    assert main(["tune", str(cfg), "--out", str(tmp_path / "x.csv"), "--no-progress"]) == 2
    assert name in capsys.readouterr().err


def test_tune_missing_file_and_bad_out(tmp_path, capsys):
    assert main(["tune", str(tmp_path / "none.toml")]) == 2
    assert "config" in capsys.readouterr().err
    assert main(["tune", "--out", str(tmp_path / "x.txt")]) == 2
    assert "--out" in capsys.readouterr().err


def test_trap_command_prints_metrics(capsys):
    assert main(["trap", "--controller", "pi", "--cycles", "0.5", "--eps0", "2.5"]) == 0
    out = capsys.readouterr().out
    assert "rms_position_error_um" in out and "stokestrap trap: pi" in out and "trapped" in out.splitlines()[-1]
    assert main(["trap", "--radius", "-3"]) == 2
    assert "radius_um" in capsys.readouterr().err
