"""Phase-diagram sweeps over (Ca, De) grids: local process pool or a Dask cluster, resumable.

Each grid point runs one LAOE simulation and is reduced to a row (regime, D_max, D_min,
limit-cycle status, wall time). Rows are appended to the CSV as points finish, so a killed
sweep keeps its finished points and a rerun skips them.
"""
from __future__ import annotations

import csv
import os
import time
import warnings
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

MODELS = ("bi", "qs")
COLUMNS = ("nu", "lam", "Ca", "De", "model", "level", "cycles", "tol", "settle_blocks", "regime", "D_max", "D_min",
           "asymmetry", "converged", "cycles_run", "wall_s", "error")
DEFAULT_TOL = 2e-4           # the solver's default step tolerance (``SolverSettings.tol``)
SETTLE_CYCLES = 5            # flow periods per settle block (``analysis.settle``)


MAX_GRID_POINTS = 10_000   # per axis; a sweep of more points would not finish (a BI point takes minutes)


def parse_grid(text: str, name: str) -> np.ndarray:
    """Grid from 'start:stop:count' (inclusive linspace), 'start:stop:count:log', or 'a,b,c':
    finite positive values, at most MAX_GRID_POINTS of them."""
    shown = text if len(text) <= 60 else text[:60] + "..."
    try:
        if ":" in text:
            parts = text.split(":")
            if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
                raise ValueError
            a, b, n = float(parts[0]), float(parts[1]), int(parts[2])
            if not (np.isfinite(a) and np.isfinite(b) and n >= 1 and 0 < a <= b):
                raise ValueError
        else:
            vals = np.array([float(x) for x in text.split(",")])
            n = len(vals)
            if not (np.all(np.isfinite(vals)) and np.all(vals > 0)):
                raise ValueError
    except ValueError:
        raise ValueError(f"{name}: expected 'start:stop:count[:log]' with finite 0 < start <= stop and count >= 1, "
                         f"or a comma-separated list of finite positive numbers; got {shown!r}") from None
    if n > MAX_GRID_POINTS:
        raise ValueError(f"{name}: {n} points is more than {MAX_GRID_POINTS} per axis; got {shown!r}")
    if ":" not in text:
        return vals
    return np.geomspace(a, b, n) if len(parts) == 4 else np.linspace(a, b, n)


@dataclass(frozen=True)
class SweepPoint:
    """One simulation of a sweep (solver units)."""

    nu: float
    lam: float
    Ca: float
    De: float
    model: str = "bi"
    level: int = 3
    cycles: float = 6.0
    A0: float = 0.5          # quasi-spherical model only: start D / (L_inf - 1)
    tol: float = DEFAULT_TOL  # BI only: step tolerance
    settle_blocks: int = 0    # BI only: settle blocks after ``cycles`` (``analysis.settle``)

    def key(self) -> tuple:
        return (round(self.nu, 10), round(self.lam, 10), round(self.Ca, 10), round(self.De, 10), self.model,
                int(self.level), round(self.cycles, 10), float(f"{self.tol:.6g}"), int(self.settle_blocks))


@dataclass
class SweepSpec:
    """A (Ca, De) grid at fixed nu and lambda."""

    nu: float
    Ca: Iterable[float]
    De: Iterable[float]
    lam: float = 1.0
    model: str = "bi"
    level: int = 3
    cycles: float = 6.0
    A0: float = 0.5
    tol: float = DEFAULT_TOL
    settle_blocks: int = 0
    points: list[SweepPoint] = field(init=False, repr=False)   # 64 points would fill the screen

    def __post_init__(self) -> None:
        from ..ranges import LEVEL_RANGE, check_nu
        check_nu(self.nu, "nu")
        if not self.lam > 0:
            raise ValueError(f"lam must be > 0, got {self.lam}")
        if self.model not in MODELS:
            raise ValueError(f"model must be one of {MODELS}, got {self.model!r}")
        if not self.cycles >= 2:
            raise ValueError(f"cycles must be >= 2 to detect a limit cycle, got {self.cycles}")
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"tol must be a positive number, got {self.tol}")
        if int(self.settle_blocks) < 0 or int(self.settle_blocks) == 1:
            raise ValueError(f"settle_blocks must be 0 or >= 2 (settling is judged block to block), got {self.settle_blocks}")
        if self.settle_blocks and self.model != "bi":
            raise ValueError(f"settle_blocks applies to the BI model only, got model {self.model!r}")
        self.Ca = [float(x) for x in self.Ca]
        self.De = [float(x) for x in self.De]
        for name, vals in (("Ca", self.Ca), ("De", self.De)):
            if not vals or not all(np.isfinite(x) and x > 0 for x in vals):
                raise ValueError(f"{name}: every grid value must be a finite number > 0, got {vals[:8]}")
        lo, hi = LEVEL_RANGE
        if self.model == "bi" and not (isinstance(self.level, (int, np.integer)) and lo <= int(self.level) <= hi):
            raise ValueError(f"level must be an integer in {lo}..{hi} for the BI model, got {self.level!r}")
        self.points = [SweepPoint(self.nu, self.lam, c, d, self.model, self.level, self.cycles, self.A0, self.tol,
                                  int(self.settle_blocks)) for d in self.De for c in self.Ca]


SCHEDULER_TIMEOUT_S = 10.0


def _connect(client_class: Any, address: str) -> Any:
    """A Dask client of the scheduler at ``address``, or a clear error within SCHEDULER_TIMEOUT_S."""
    try:
        return client_class(address, timeout=SCHEDULER_TIMEOUT_S)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"--scheduler: no Dask scheduler answered at {address!r} within "
                         f"{SCHEDULER_TIMEOUT_S:g} s ({type(exc).__name__})") from None


def run_point(p: SweepPoint) -> dict[str, Any]:
    """Simulate one grid point and reduce it to a row; a failure is a row with its error."""
    from types import SimpleNamespace

    from .regimes import analyse_regime

    t0 = time.perf_counter()
    row: dict[str, Any] = {k: v for k, v in asdict(p).items() if k in COLUMNS}
    try:
        if p.model == "qs":
            from .quasispherical import simulate_quasispherical
            t, D = simulate_quasispherical(p.nu, p.Ca, p.De, p.lam, cycles=p.cycles, A0=p.A0)
            traj: Any = SimpleNamespace(t=t, D=D, attrs={"De": p.De})
        else:
            import bisolver
            v = bisolver.make_vesicle(nu=p.nu, level=p.level, shape="prolate", relax=True)
            flow = bisolver.LAOE(Ca=p.Ca, De=p.De)
            traj = bisolver.simulate(v, flow, lam=p.lam, t_end=p.cycles / p.De, tol=p.tol)
        settled, cycles_run = True, None
        if p.settle_blocks and p.model == "bi":
            from .settle import settle_limit_cycle
            rep = settle_limit_cycle(bisolver.Vesicle(traj.final_vertices, v.faces), flow, p.lam, SETTLE_CYCLES,
                                     p.settle_blocks, tol=p.tol)
            # classified on the last settle block; converged only if the blocks settled too
            traj, settled, cycles_run = rep.last_block, rep.settled, p.cycles + rep.cycles
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = analyse_regime(traj)
        row.update(regime=r.regime, D_max=r.D_max, D_min=r.D_min, asymmetry=r.asymmetry,
                   converged=bool(r.converged and settled), cycles_run=r.cycles if cycles_run is None else cycles_run,
                   error="")
    except Exception as exc:  # a failed point is recorded, never silently dropped
        row.update(regime="failed", D_max=np.nan, D_min=np.nan, asymmetry=np.nan, converged=False,
                   cycles_run=0, error=f"{type(exc).__name__}: {exc}"[:300])
    row["wall_s"] = time.perf_counter() - t0
    return row


def _done_keys(path: Path) -> set[tuple]:
    if not path.exists():
        return set()
    keys = set()
    with path.open() as fh:
        for r in csv.DictReader(fh):
            if r.get("regime") in (None, "", "failed"):
                continue   # failed points are retried
            keys.add(SweepPoint(float(r["nu"]), float(r["lam"]), float(r["Ca"]), float(r["De"]), r["model"],
                                int(float(r["level"])), float(r["cycles"]), tol=float(r.get("tol") or DEFAULT_TOL),
                                settle_blocks=int(float(r.get("settle_blocks") or 0))).key())
    return keys


def _upgrade_columns(path: Path) -> None:
    """Rewrite a table written before the tol/settle_blocks columns existed with them filled
    in (its runs used the default tolerance and no settling), so that rows stay aligned."""
    if not path.exists() or path.stat().st_size == 0:
        return
    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        header = tuple(reader.fieldnames or ())
        rows = list(reader)
    if header == COLUMNS:
        return
    unknown = set(header) - set(COLUMNS)
    if unknown:
        raise ValueError(f"{path}: not a sweep table (unknown columns {sorted(unknown)}); use a new --out file")
    defaults = {"tol": DEFAULT_TOL, "settle_blocks": 0}
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (r[k] if k in r else defaults.get(k, "")) for k in COLUMNS})
    tmp.replace(path)


def run_sweep(spec: SweepSpec, out: str | Path, workers: int | None = None, scheduler: str | None = None,
              progress: bool = True) -> "Any":
    """Run every point of ``spec`` not yet in ``out`` (CSV); return the full table (pandas).

    ``scheduler`` is a Dask scheduler address ("tcp://host:8786", or a ``distributed.Client``);
    otherwise a local process pool with ``workers`` processes (default: all cores; 1 runs inline).
    """
    import pandas as pd
    from tqdm.auto import tqdm

    out = Path(out)
    _upgrade_columns(out)
    done = _done_keys(out)
    todo = [p for p in spec.points if p.key() not in done]
    new_file = not out.exists() or out.stat().st_size == 0
    fh = out.open("a", newline="")
    writer = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
    if new_file:
        writer.writeheader()
        fh.flush()
    bar = tqdm(total=len(todo), desc="sweep", unit="pt", disable=not progress or not todo)

    def record(row: dict[str, Any]) -> None:
        writer.writerow(row)
        fh.flush()
        bar.update(1)
        bar.set_postfix_str(f"Ca={row['Ca']:.3g} De={row['De']:.3g} {row['regime']}")

    try:
        if scheduler is not None:
            from distributed import Client, as_completed as dask_completed
            client = scheduler if isinstance(scheduler, Client) else _connect(Client, scheduler)
            try:
                futures = client.map(run_point, todo, pure=False)
                for fut in dask_completed(futures):
                    record(fut.result())
            finally:
                if not isinstance(scheduler, Client):
                    client.close()
        elif workers == 1 or len(todo) <= 1:
            for p in todo:
                record(run_point(p))
        else:
            n = workers or os.cpu_count() or 1
            with ProcessPoolExecutor(max_workers=n) as pool:
                futs = [pool.submit(run_point, p) for p in todo]
                for fut in as_completed(futs):
                    record(fut.result())
    finally:
        bar.close()
        fh.close()
    return pd.read_csv(out)


def plot_phase_diagram(table: Any, out: str | Path | None = None, lam: float | None = None):
    """Regimes in the (De, Ca) plane with the analytic boundaries (Eqs. CaDe1, CaDe2); returns
    the Figure (also written to ``out`` when given).

    D0 for the analytic lines is the largest D_max of the runs (the paper takes it from its
    runs at the highest Ca and De).
    """
    from .plots import new_figure, save_figure
    from .quasispherical import phase_boundaries

    df = table[table["regime"] != "failed"]
    lam = float(df["lam"].iloc[0]) if lam is None else lam
    fig, ax = new_figure(figsize=(5, 4))
    style = {"symmetrical": ("o", "tab:blue"), "reorienting": ("s", "tab:orange"), "pulsating": ("^", "tab:green")}
    for reg, (m, c) in style.items():
        d = df[df["regime"] == reg]
        ax.scatter(d["De"], d["Ca"], marker=m, color=c, label=reg, s=28,
                   facecolors=[c if cv else "none" for cv in d["converged"].astype(bool)] if len(d) else None)
    if len(df):
        D0 = float(np.clip(df["D_max"].max(), 1e-3, 0.999))
        s1, s2 = phase_boundaries(D0, lam)
        de = np.linspace(0, df["De"].max() * 1.05, 50)
        ax.plot(de, s1 * de, "k--", lw=1, label=f"Eq. CaDe1: Ca = {s1:.2f} De")
        ax.plot(de, s2 * de, "k-", lw=1, label=f"Eq. CaDe2: Ca = {s2:.2f} De")
        ax.set_ylim(0, df["Ca"].max() * 1.05)
        ax.set_title(f"nu = {df['nu'].iloc[0]:g}, lambda = {lam:g}, D0 = {D0:.3f} ({df['model'].iloc[0]})")
    ax.set_xlabel("De")
    ax.set_ylabel("Ca")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return save_figure(fig, out, dpi=120)
