"""Accuracy versus cost of the solver: one LAOE case over mesh levels and step tolerances.

Every run is compared with the finest (highest level, tightest tolerance) on a common time
grid: max |D - D_ref|, max |N1 - N1_ref| / max |N1_ref|, and its own area and volume drift,
next to its wall time. The table is written as CSV and Markdown with an error-versus-time plot.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np


@dataclass(frozen=True)
class AccuracyCase:
    """The fixed LAOE case of the study (solver units)."""

    nu: float = 0.9
    Ca: float = 10.0
    De: float = 1.0
    lam: float = 1.0
    cycles: float = 1.0


def _run(case: AccuracyCase, level: int, tol: float) -> tuple[Any, float]:
    import bisolver
    v = bisolver.make_vesicle(nu=case.nu, level=level, shape="prolate", relax=True)
    t0 = time.perf_counter()
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=case.Ca, De=case.De), lam=case.lam,
                             t_end=case.cycles / case.De, tol=tol)
    return traj, time.perf_counter() - t0


def accuracy_table(case: AccuracyCase = AccuracyCase(), levels: Sequence[int] = (2, 3, 4),
                   tols: Sequence[float] = (1e-2, 1e-3, 1e-4), progress: bool = True) -> "Any":
    """Run every (level, tol) and compare with the finest; returns a pandas DataFrame."""
    import pandas as pd
    from tqdm.auto import tqdm

    combos = [(lv, tol) for lv in sorted(levels) for tol in sorted(tols, reverse=True)]
    runs = {}
    for lv, tol in tqdm(combos, desc="accuracy", disable=not progress):
        runs[(lv, tol)] = _run(case, lv, tol)
    ref_traj, _ = runs[(max(levels), min(tols))]
    grid = np.linspace(0.0, case.cycles / case.De, 201)
    D_ref = np.interp(grid, ref_traj.t, ref_traj.D)
    N1_ref = np.interp(grid, ref_traj.t, ref_traj.N1)
    scale = max(np.max(np.abs(N1_ref)), 1e-12)
    rows = []
    for (lv, tol), (traj, wall) in runs.items():
        a, v = traj.drift()
        rows.append({
            "level": lv, "tol": tol, "steps": len(traj) - 1, "wall_s": wall,
            "D_err": float(np.max(np.abs(np.interp(grid, traj.t, traj.D) - D_ref))),
            "N1_rel_err": float(np.max(np.abs(np.interp(grid, traj.t, traj.N1) - N1_ref)) / scale),
            "area_drift": a, "volume_drift": v, "reference": (lv, tol) == (max(levels), min(tols)),
        })
    return pd.DataFrame(rows)


FINDINGS_MARKER = "<!-- findings: text from here on is kept when the table is regenerated -->"


def write_accuracy_outputs(table: "Any", out_dir: str | Path, case: AccuracyCase) -> dict[str, Path]:
    """CSV, Markdown table and error-versus-wall-time plot (``plot_accuracy``) into ``out_dir``."""
    out = Path(out_dir)
    if not out.is_dir():
        raise FileNotFoundError(f"folder {out} does not exist (create it first)")
    paths = {"csv": out / "accuracy.csv", "md": out / "accuracy.md", "png": out / "accuracy.png"}
    table.to_csv(paths["csv"], index=False)
    head = (f"Accuracy versus cost: LAOE nu = {case.nu}, Ca = {case.Ca}, De = {case.De}, lambda = {case.lam}, "
            f"{case.cycles} cycle(s). Errors against the finest run (marked reference).\n\n"
            f"Regenerate: `bisolver accuracy --nu {case.nu:g} --ca {case.Ca:g} --de {case.De:g} --lam {case.lam:g} "
            f"--cycles {case.cycles:g} --levels {','.join(str(int(x)) for x in sorted(set(table['level'])))} "
            f"--tols {','.join(f'{x:g}' for x in sorted(set(table['tol']), reverse=True))} --out docs --overwrite`\n\n")
    cols = ["level", "tol", "steps", "wall_s", "D_err", "N1_rel_err", "area_drift", "volume_drift", "reference"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in table.iterrows():
        lines.append("| " + " | ".join(f"{r[c]:.3g}" if isinstance(r[c], float) else str(r[c]) for c in cols) + " |")
    kept = ""
    if paths["md"].exists():   # the hand-written findings below the marker survive a rerun
        old = paths["md"].read_text()
        if FINDINGS_MARKER in old:
            kept = "\n" + old[old.index(FINDINGS_MARKER):]
    paths["md"].write_text(head + "\n".join(lines) + "\n" + kept)
    plot_accuracy(table, paths["png"])
    return paths


def plot_accuracy(table: "Any", out: str | Path | None = None):
    """D error against wall time, one line per mesh level; returns the Figure (also written to
    ``out`` when given)."""
    from .plots import new_figure, save_figure
    fig, ax = new_figure(figsize=(5, 4))
    sub = table[~table["reference"]]
    for lv, d in sub.groupby("level"):
        ax.loglog(d["wall_s"], d["D_err"], "o-", label=f"level {lv}")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel("max |D - D_ref|")
    ax.legend()
    ax.set_title("what accuracy costs in time")
    fig.tight_layout()
    return save_figure(fig, out)
