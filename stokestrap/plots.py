"""Figures of a virtual experiment: true and measured D (time and Lissajous), trap error, and
the realised against the commanded strain rate."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .scene import particle_label


def new_figure(nrows: int = 1, ncols: int = 1, **kw: Any):
    """(Figure, axes) as ``plt.subplots``, but not kept by pyplot (closed at once): the caller
    owns the figure, a notebook shows it once as a cell's value, and no backend is chosen here
    (the command line picks Agg; a notebook keeps its own)."""
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(nrows, ncols, **kw)
    plt.close(fig)
    return fig, axes


def plot_experiment(series: dict[str, np.ndarray], out: str | Path | None = None, title: str = ""):
    """Four panels from the per-step series of ``run_experiment`` (or ``read_experiment``);
    returns the Figure (also written to ``out`` when given)."""
    t = series["t_s"]
    fig, ax = new_figure(2, 2, figsize=(11, 7))
    a = ax[0, 0]
    a.plot(t, series["D_true"], color="tab:purple", label="D true (model)")
    ok = np.isfinite(series["D_measured"])
    a.plot(t[ok], series["D_measured"][ok], ".", ms=2, color="k", label="D measured (frames)")
    a.axvline(0.0, color="0.6", lw=0.8)
    a.set_xlabel("t (s)  [t < 0: equilibration]")
    a.set_ylabel("D")
    a.legend(fontsize=7)
    a = ax[0, 1]
    lab = t >= 0
    a.plot(series["eps_ref_per_s"][lab], series["D_true"][lab], color="tab:purple", label="true")
    okl = ok & lab
    a.plot(series["eps_ref_per_s"][okl], series["D_measured"][okl], ".", ms=2, color="k", label="measured")
    a.set_xlabel(r"$\dot\epsilon_x$ reference (1/s)")
    a.set_ylabel("D")
    a.legend(fontsize=7)
    a = ax[1, 0]
    pos = series["position_um"]
    a.plot(t, pos[:, 0], label="x")
    a.plot(t, pos[:, 1], label="y")
    a.set_xlabel("t (s)")
    a.set_ylabel("position error (um)")
    a.legend(fontsize=7)
    a = ax[1, 1]
    a.plot(t, series["eps_ref_per_s"], "k--", lw=1, label="commanded (LAOE reference)")
    a.plot(t, series["eps_x_per_s"], color="tab:red", lw=1, label="realised")
    a.set_xlabel("t (s)")
    a.set_ylabel(r"$\dot\epsilon_x$ (1/s)")
    a.legend(fontsize=7)
    import textwrap
    fig.suptitle("\n".join(textwrap.wrap(title, 110)), fontsize=9)
    fig.tight_layout()
    if out is not None:
        fig.savefig(Path(out), dpi=110)
    return fig


def summary_line(result: Any) -> str:
    """One line: trap error, strain tracking, D error, real-time factor."""
    m = result.metrics
    d = m.get("D_rms_error", float("nan"))
    d_txt = f", D RMS error {d:.4f}" if np.isfinite(d) else ""
    return (f"{result.scene.name}: {particle_label(result.scene.vesicle.model)}, {'trapped' if m['trapped'] else 'ESCAPED'}, "
            f"RMS position error {m['rms_position_error_um']:.3f} um, strain-rate error "
            f"{100 * m['strain_rate_rel_rms_error']:.2f}%{d_txt}, {m['simulated_s']:.1f} s simulated in "
            f"{m['wall_s']:.1f} s ({m['realtime_factor']:.2f}x real time)")
