"""Controller tuning studies: one-at-a-time sweeps around a baseline, MPC against the PI baseline.

Studies (each varies one thing, the rest at the baseline): MPC horizon, strain weight w_eps,
translation-smoothness weight w_dU, control period (latency scaled with it), loop latency
(image to actuation), regulator-lag
variant (ideal / lagged / slow), PI gains, PI feedforward lead (a preview that offsets the
regulator and loop delay, ~56 ms in total at T = 2 s). The control-period, latency and regulator studies
run the PI baseline too. Every row holds the metrics of trap.run_trap averaged over the seeds:
RMS and maximum position error in x and y, strain-rate relative RMS error, amplitude ratio
and phase lag at the LAOE frequency, escape events, controller time p95/max and input total
variation. Configuration: TuneConfig, or a TOML file with [trap], [tune], [mpc], [pi] tables
(docs/tuning.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .control.mpc import MPCConfig
from .control.pi import PIConfig
from .device.regulator import PressureRegulator
from .trap import LARGEST_EPS0_PER_S, TrapConfig, run_trap

REGULATOR_VARIANTS = {
    "ideal": lambda: PressureRegulator.ideal(),
    "lagged": lambda: PressureRegulator(),                               # paper: 20 ms rise, 300 ms settle
    "slow": lambda: PressureRegulator(rise_s=0.040, settle_s=0.600),     # twice the paper's lag
}

COLUMNS = ["study", "value", "controller", "regulator", "horizon", "control_period_s", "w_eps", "w_dU",
           "k_p_per_s", "k_i_per_s2", "seeds",
           "rms_x_error_um", "rms_y_error_um", "max_x_error_um", "max_y_error_um",
           "rms_position_error_um", "max_position_error_um",
           "strain_rate_rel_rms_error", "strain_rate_rel_rms_error_instant",
           "strain_amplitude_ratio", "strain_phase_lag_rad", "escape_events",
           "solver_ms_median", "solver_ms_p95", "solver_ms_max", "solver_cpu_ms_median", "solver_cpu_ms_max",
           "input_total_variation_pa_per_s",
           "solver_failures"]

TRAP_KEYS = ("period_s", "eps0_per_s", "cycles", "radius_um", "centroid_noise_um", "control_period_s",
             "latency_s", "pressure_noise_pa", "drift_um_per_s", "settle_s", "p_min_pa", "p_max_pa",
             "rate_limit_pa_per_s", "brownian", "regulators")


STUDY_LISTS = ("horizons", "w_eps", "w_dU", "control_periods_s", "regulators", "latencies_s", "pi_gains", "pi_leads_s")
MAX_RUNS = 10_000   # trap runs of one study (each a second or so): more is a typo, not a study

DEFAULT_TRAP = dict(period_s=2.0, eps0_per_s=LARGEST_EPS0_PER_S, cycles=2.0, radius_um=10.0,
                    centroid_noise_um=0.02)


@dataclass
class TuneConfig:
    """trap: TrapConfig overrides of the baseline scenario; lists of values per study (an empty
    list skips that study); seeds: random seeds each point is averaged over."""

    trap: dict = field(default_factory=lambda: dict(DEFAULT_TRAP))
    mpc: dict = field(default_factory=dict)
    pi: dict = field(default_factory=dict)
    horizons: list = field(default_factory=lambda: [5, 10, 20, 40])
    w_eps: list = field(default_factory=lambda: [1.0, 10.0, 100.0])
    w_dU: list = field(default_factory=lambda: [0.0, 1e-3, 1e-2])
    control_periods_s: list = field(default_factory=lambda: [0.015, 0.030, 0.060])
    regulators: list = field(default_factory=lambda: ["ideal", "lagged", "slow"])
    latencies_s: list = field(default_factory=lambda: [0.0, 0.020, 0.045, 0.090])
    pi_gains: list = field(default_factory=lambda: [[3.0, 3.0], [6.0, 6.0], [10.0, 10.0]])
    pi_leads_s: list = field(default_factory=lambda: [0.0, 0.028, 0.056])
    seeds: list = field(default_factory=lambda: [0])

    def __post_init__(self) -> None:
        from .config import show
        for name in ("trap", "mpc", "pi"):
            if not isinstance(getattr(self, name), dict):
                raise ValueError(f"{name}: must be a table, got {show(getattr(self, name))}")
        for name in STUDY_LISTS + ("seeds",):
            if not isinstance(getattr(self, name), (list, tuple)):
                raise ValueError(f"tune.{name}: must be a list, got {show(getattr(self, name))}")
        self.check_size()
        for k in self.trap:
            if k not in TRAP_KEYS:
                raise ValueError(f"trap.{k}: unknown key; allowed: {', '.join(TRAP_KEYS)}")
        if "regulators" in self.trap and self.trap["regulators"] not in REGULATOR_VARIANTS:
            raise ValueError(f"trap.regulators: must be one of {tuple(REGULATOR_VARIANTS)}")
        try:
            self.base_trap()                     # validates every trap value
            MPCConfig(**self.mpc)
            PIConfig(**self.pi)
        except TypeError as exc:
            raise ValueError(f"mpc/pi: {exc}") from None
        for h in self.horizons:
            MPCConfig(horizon=h)
        for name in ("w_eps", "w_dU"):
            for v in getattr(self, name):
                MPCConfig(**{name: v})
        for Ts in self.control_periods_s:
            if not (isinstance(Ts, (int, float)) and 0 < Ts <= self.base_trap().period_s / 10):
                raise ValueError(f"tune.control_periods_s: each must be in (0, period_s/10], got {Ts}")
        for lat in self.latencies_s:
            if not (isinstance(lat, (int, float)) and 0 <= lat <= 10 * self.base_trap().control_period_s):
                raise ValueError(f"tune.latencies_s: each must be in [0, 10 control_period_s], got {lat}")
        for r in self.regulators:
            if r not in REGULATOR_VARIANTS:
                raise ValueError(f"tune.regulators: {show(r)} is not one of {tuple(REGULATOR_VARIANTS)}")
        for g in self.pi_gains:
            if len(g) != 2:
                raise ValueError(f"tune.pi_gains: each entry must be [k_p, k_i], got {show(g)}")
            PIConfig(k_p_per_s=float(g[0]), k_i_per_s2=float(g[1]))
        for lead in self.pi_leads_s:
            PIConfig(lead_s=lead)
        if not self.seeds or not all(isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in self.seeds):
            raise ValueError(f"tune.seeds: must be a non-empty list of integers >= 0, got {show(self.seeds)}")

    def n_runs(self) -> int:
        """Trap runs of the study: its points (plan) times the seeds."""
        per_controller = {"control_periods_s": 2, "latencies_s": 2, "regulators": 2}
        points = 3 + sum(per_controller.get(name, 1) * len(getattr(self, name)) for name in STUDY_LISTS)
        return points * len(self.seeds)

    def check_size(self) -> None:
        """Refuse up front a study too large to run (README: sizes)."""
        n = self.n_runs()
        if n > MAX_RUNS:
            raise ValueError(f"tune: {n} trap runs (the studies' values x {len(self.seeds)} seed(s)) is more than "
                             f"the {MAX_RUNS} allowed; shorten the lists in [tune] or use fewer seeds")

    def base_trap(self, **changes) -> TrapConfig:
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in self.trap.items()}
        kw.update(changes)
        return TrapConfig(mpc=MPCConfig(**self.mpc), pi=PIConfig(**self.pi), **kw)

    @classmethod
    def from_toml(cls, path: str | Path) -> "TuneConfig":
        from .scene import read_toml
        return cls.from_dict(read_toml(path, "tuning")[0])

    @classmethod
    def from_dict(cls, data: dict) -> "TuneConfig":
        from .config import show
        if not isinstance(data, dict):
            raise ValueError(f"a tuning configuration must be a table, got {type(data).__name__}")
        allowed = {"trap", "tune", "mpc", "pi"}
        for k in data:
            if k not in allowed:
                raise ValueError(f"{show(k).strip(chr(39))}: unknown table; allowed: [trap], [tune], [mpc], [pi]")
            if not isinstance(data[k], dict):
                raise ValueError(f"[{k}]: must be a table, got {show(data[k])}")
        tune = dict(data.get("tune", {}))
        names = {f.name for f in fields(cls)} - {"trap", "mpc", "pi"}
        for k in tune:
            if k not in names:
                raise ValueError(f"tune.{show(k).strip(chr(39))}: unknown key; allowed: {', '.join(sorted(names))}")
        trap = {**DEFAULT_TRAP, **data.get("trap", {})}
        return cls(trap=trap,
                   mpc=dict(data.get("mpc", {})), pi=dict(data.get("pi", {})), **tune)


@dataclass(frozen=True)
class Point:
    """One run specification of a study."""

    study: str
    value: Any
    controller: str
    trap: TrapConfig


def plan(cfg: TuneConfig) -> list[Point]:
    """Every run of the studies, in order (baselines first)."""
    base = cfg.base_trap()
    pts = [Point("baseline", "", "mpc", base), Point("baseline", "", "pi", replace(base, controller="pi")),
           Point("baseline", "", "none", replace(base, controller="none"))]
    for h in cfg.horizons:
        pts.append(Point("horizon", h, "mpc", replace(base, mpc=replace(base.mpc, horizon=int(h)))))
    for w in cfg.w_eps:
        pts.append(Point("w_eps", w, "mpc", replace(base, mpc=replace(base.mpc, w_eps=float(w)))))
    for w in cfg.w_dU:
        pts.append(Point("w_dU", w, "mpc", replace(base, mpc=replace(base.mpc, w_dU=float(w)))))
    lat_frac = base.latency_s / base.control_period_s
    for Ts in cfg.control_periods_s:
        for c in ("mpc", "pi"):
            pts.append(Point("control_period_s", Ts, c, replace(base, controller=c, control_period_s=float(Ts),
                                                               latency_s=lat_frac * float(Ts))))
    for lat in cfg.latencies_s:
        for c in ("mpc", "pi"):
            pts.append(Point("latency_s", lat, c, replace(base, controller=c, latency_s=float(lat))))
    for r in cfg.regulators:
        for c in ("mpc", "pi"):
            pts.append(Point("regulator", r, c, replace(base, controller=c, regulators="lagged",
                                                        regulator=REGULATOR_VARIANTS[r]())))
    for kp, ki in cfg.pi_gains:
        pts.append(Point("pi_gains", f"{kp:g}/{ki:g}", "pi",
                         replace(base, controller="pi", pi=PIConfig(k_p_per_s=float(kp), k_i_per_s2=float(ki),
                                                                   lead_s=base.pi.lead_s))))
    for lead in cfg.pi_leads_s:
        pts.append(Point("pi_lead_s", lead, "pi", replace(base, controller="pi", pi=replace(base.pi, lead_s=float(lead)))))
    return pts


def _regulator_name(t: TrapConfig) -> str:
    if t.regulator is None:
        return t.regulators
    for name, make in REGULATOR_VARIANTS.items():
        r = make()
        if (r.kind, r.rise_s, r.settle_s) == (t.regulator.kind, t.regulator.rise_s, t.regulator.settle_s):
            return name
    return "custom"


def run_point(p: Point, seeds: Iterable[int]) -> dict:
    """Run one point for each seed and average the metrics (escape events are summed)."""
    ms = []
    for s in seeds:
        ms.append(run_trap(config=replace(p.trap, seed=int(s), controller=p.controller)).metrics)
    avg = lambda k: float(np.nanmean([m[k] for m in ms])) if any(np.isfinite(m[k]) for m in ms) else math.nan
    t = p.trap
    row = dict(study=p.study, value=p.value, controller=p.controller, regulator=_regulator_name(t),
               horizon=t.mpc.horizon if p.controller == "mpc" else "", control_period_s=t.control_period_s,
               w_eps=t.mpc.w_eps if p.controller == "mpc" else "", w_dU=t.mpc.w_dU if p.controller == "mpc" else "",
               k_p_per_s=t.pi.k_p_per_s if p.controller == "pi" else "",
               k_i_per_s2=t.pi.k_i_per_s2 if p.controller == "pi" else "", seeds=len(ms))
    for k in ("rms_x_error_um", "rms_y_error_um", "max_x_error_um", "max_y_error_um", "rms_position_error_um",
              "max_position_error_um", "strain_rate_rel_rms_error", "strain_rate_rel_rms_error_instant",
              "strain_amplitude_ratio", "strain_phase_lag_rad", "input_total_variation_pa_per_s"):
        row[k] = avg(k)
    row["escape_events"] = int(sum(m["escape_events"] for m in ms))
    row["solver_failures"] = int(sum(m["solver_failures"] for m in ms))
    row["solver_ms_median"] = avg("controller_ms_median")
    row["solver_ms_p95"] = avg("controller_ms_p95")
    row["solver_ms_max"] = float(np.max([m["controller_ms_max"] for m in ms]))
    row["solver_cpu_ms_median"] = avg("mpc_solve_cpu_ms_median")
    row["solver_cpu_ms_max"] = float(np.max([m["mpc_solve_cpu_ms_max"] for m in ms]))
    return row


def _run_point_job(job: tuple[Point, list[int]]) -> dict:
    return run_point(*job)


def run_tuning(cfg: TuneConfig, progress: bool = True, workers: int | None = None):
    """Run every point of plan(cfg); returns a pandas DataFrame with COLUMNS, rows in plan order.

    workers: local processes, as ``bisolver sweep`` (default: all cores; 1 runs inline). Every
    point is seeded, so the table is the same for any number of workers except the controller
    wall-clock columns (solver_ms_*), which measure the machine under whatever else it runs;
    solver_cpu_ms_* count the MPC thread's own CPU time and hold under load.
    """
    import os

    import pandas as pd
    from tqdm.auto import tqdm

    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int) or workers < 1):
        raise ValueError(f"workers must be an integer >= 1, got {workers!r}")
    pts = plan(cfg)
    jobs = [(p, list(cfg.seeds)) for p in pts]
    n = min(workers or os.cpu_count() or 1, len(jobs))
    with tqdm(total=len(jobs), desc="tune", unit="run", disable=not progress) as bar:
        if n <= 1:
            rows = []
            for job in jobs:
                rows.append(_run_point_job(job))
                bar.update(1)
        else:
            from concurrent.futures import ProcessPoolExecutor
            with ProcessPoolExecutor(max_workers=n) as pool:
                rows = []
                for row in pool.map(_run_point_job, jobs):   # results in plan order
                    rows.append(row)
                    bar.update(1)
    return pd.DataFrame(rows, columns=COLUMNS)


def plot_tuning(df, path: str | Path | None = None):
    """One column per study, rows: position error (x, y), strain error, solver p95/max, input TV.
    Returns the Figure (also written to ``path`` when given)."""
    from .plots import new_figure

    studies = [s for s in ("horizon", "w_eps", "w_dU", "control_period_s", "latency_s", "regulator", "pi_gains",
                           "pi_lead_s")
               if (df.study == s).any()]
    base = df[df.study == "baseline"].set_index("controller")
    rows = [("rms_x_error_um", "rms_y_error_um", "RMS position error (um)"),
            ("max_x_error_um", "max_y_error_um", "max position error (um)"),
            ("strain_rate_rel_rms_error", None, "strain-rate rel. RMS error"),
            ("strain_phase_lag_rad", "strain_amplitude_ratio", "phase lag (rad) / amplitude ratio"),
            ("solver_ms_p95", "solver_ms_max", "controller time p95 / max (ms)"),
            ("input_total_variation_pa_per_s", None, "input total variation (Pa/s)")]
    fig, axes = new_figure(len(rows), max(len(studies), 1), figsize=(3.2 * max(len(studies), 1), 13), squeeze=False)
    for j, st in enumerate(studies):
        sub = df[df.study == st]
        for i, (k1, k2, label) in enumerate(rows):
            ax = axes[i, j]
            for ctrl, style in (("mpc", "o-"), ("pi", "s--")):
                d = sub[sub.controller == ctrl]
                if d.empty:
                    if ctrl in base.index and not st.startswith("pi_"):
                        ax.axhline(base.loc[ctrl, k1], color="C1" if ctrl == "pi" else "C0", ls=":", lw=1,
                                   label=f"{ctrl} baseline")
                    continue
                x = [str(v) for v in d.value]
                tag = ("lag" if "phase" in k1 else k1.split("_")[1]) if k2 else ""
                ax.plot(x, d[k1], style, color="C0" if ctrl == "mpc" else "C1", label=f"{ctrl} {tag}")
                if k2:
                    tag = k2.split("_")[1] if "error" in k2 else ("ratio" if "ratio" in k2 else "max")
                    ax.plot(x, d[k2], style, color="C2" if ctrl == "mpc" else "C3", alpha=0.7, label=f"{ctrl} {tag}")
            if i == 0:
                ax.set_title(st)
            if j == 0:
                ax.set_ylabel(label)
            if k1 == "strain_rate_rel_rms_error" or k1.startswith("solver"):
                ax.set_yscale("log")
            ax.tick_params(labelsize=7)
            ax.legend(fontsize=6)
    fig.tight_layout()
    if path is not None:
        fig.savefig(Path(path), dpi=110)
    return fig
