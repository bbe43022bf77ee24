"""Figures of a trajectory in the paper's styles: D(t) with the strain rate, Lissajous curves
of D, N1 and N2 against Ca_x (the cycle in four quarters), stress versus time, Fourier spectra,
and shape snapshots over a cycle.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

QUARTER_STYLES = ("-", "--", "-.", ":")


def new_figure(nrows: int = 1, ncols: int = 1, **kw: Any):
    """(Figure, axes) as ``plt.subplots``, but not kept by pyplot (closed at once): the caller
    owns the figure, a notebook shows it once as a cell's value, a loop of plots keeps nothing
    open, and no backend is chosen here (the command line picks Agg; a notebook keeps its own)."""
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(nrows, ncols, **kw)
    plt.close(fig)
    return fig, axes


def save_figure(fig: Any, out: str | Path | None, dpi: int = 110) -> Any:
    """Write ``fig`` to ``out`` (if given) and return the figure."""
    if out is not None:
        fig.savefig(Path(out), dpi=dpi)
    return fig


def _period(traj: Any) -> float | None:
    De = float(traj.attrs.get("De", 0) or 0)
    return 1.0 / De if De > 0 else None


def remesh_times(traj: Any) -> np.ndarray:
    """Times of the run's remeshes (empty for a fixed mesh)."""
    return np.array([float(e["t"]) for e in getattr(traj, "remesh_events", [])], dtype=float)


def plot_deformation(ax, traj: Any) -> None:
    """D(t) and the instantaneous strain rate Ca_x/Ca (paper's Fig. deform_comp); remeshes as
    thin grey vertical lines."""
    Ca = float(traj.attrs.get("Ca", 1.0) or 1.0)
    ax.plot(traj.t, traj.D, color="tab:purple", label="D")
    ax.plot(traj.t, np.asarray(traj.Ca_x) / Ca, "k:", lw=1, label=r"$\dot\epsilon/Ca$")
    for k, t in enumerate(remesh_times(traj)):
        ax.axvline(t, color="0.6", lw=0.6, zorder=0, label=f"remesh ({len(traj.remesh_events)})" if k == 0 else None)
    ax.set_xlabel("t")
    ax.set_ylabel("D")
    ax.legend(fontsize=7)


def plot_lissajous(ax, traj: Any, name: str = "D", last_cycles: int = 1) -> None:
    """y against Ca_x over the last cycle(s), each quarter of the cycle in its own line style."""
    t, x, y = np.asarray(traj.t), np.asarray(traj.Ca_x), np.asarray(getattr(traj, name))
    P = _period(traj)
    if P is not None and t[-1] - t[0] >= P:
        keep = t >= t[-1] - last_cycles * P - 1e-12
        t, x, y = t[keep], x[keep], y[keep]
        q = np.floor(((t / P) % 1.0) * 4).astype(int) % 4
        for k in range(4):
            m = q == k
            ax.plot(np.where(m, x, np.nan), np.where(m, y, np.nan), QUARTER_STYLES[k], color="tab:purple",
                    label=f"{k}/4-{k + 1}/4 T")
        ax.legend(fontsize=6)
    else:
        ax.plot(x, y, color="tab:purple")
    ax.set_xlabel(r"$Ca_x$")
    ax.set_ylabel(name)


def plot_stress(ax, traj: Any) -> None:
    """N1, N2 against time with the strain-rate direction."""
    Ca = float(traj.attrs.get("Ca", 1.0) or 1.0)
    ax.plot(traj.t, traj.N1, label="N1")
    ax.plot(traj.t, traj.N2, label="N2")
    ax.plot(traj.t, 10 * np.asarray(traj.Ca_x) / Ca, "k:", lw=1, label="rigid sphere N1")
    for t in remesh_times(traj):
        ax.axvline(t, color="0.6", lw=0.6, zorder=0)
    ax.set_xlabel("t")
    ax.set_ylabel("normal stress differences")
    ax.legend(fontsize=7)


def plot_spectrum(ax, traj: Any, n: int = 7) -> None:
    """Fourier amplitudes of N1 and N2 at harmonics 1..n (limit cycle)."""
    from .fourier import fourier_modes
    k = np.arange(1, n + 1)
    for off, name in ((-0.18, "N1"), (0.18, "N2")):
        try:
            ax.bar(k + off, fourier_modes(traj, name, n=n), width=0.35, label=name)
        except ValueError:
            pass
    ax.set_xlabel("harmonic k")
    ax.set_ylabel("|f(k)|")
    ax.set_yscale("log")
    ax.legend(fontsize=7)


def plot_trajectory(traj: Any, out: str | Path | None = None):
    """Six-panel summary figure of a run: D(t), D Lissajous, N1/N2(t), N1 and N2 Lissajous,
    spectra. Returns the Figure (also written to ``out`` when given)."""
    fig, axes = new_figure(2, 3, figsize=(13, 7))
    plot_deformation(axes[0, 0], traj)
    plot_lissajous(axes[0, 1], traj, "D")
    plot_stress(axes[0, 2], traj)
    plot_lissajous(axes[1, 0], traj, "N1")
    plot_lissajous(axes[1, 1], traj, "N2")
    if _period(traj) is not None and traj.t[-1] - traj.t[0] >= _period(traj):
        plot_spectrum(axes[1, 2], traj)
    else:
        axes[1, 2].set_axis_off()
    a = traj.attrs
    fig.suptitle(f"nu = {a.get('nu', '?')}, Ca = {a.get('Ca', '?')}, De = {a.get('De', '?')}, "
                 f"lambda = {a.get('lam', '?')}, level {a.get('level', '?')}")
    fig.tight_layout()
    return save_figure(fig, out)


def last_cycle_snapshots(traj: Any) -> np.ndarray:
    """Indices of the distinct shape snapshots over the last flow cycle (the whole run if it is
    shorter than a cycle, or the flow is steady)."""
    ts = np.asarray(traj.shape_t, dtype=float)
    if ts.size == 0:
        return np.zeros(0, dtype=int)
    P = _period(traj) or (ts[-1] - ts[0])
    keep = np.nonzero(ts >= ts[-1] - P - 1e-9 * max(P, 1.0))[0]
    _, first = np.unique(np.round(ts[keep], 12), return_index=True)   # a time stored twice counts once
    return keep[np.sort(first)]


def plot_snapshots(traj: Any, out: str | Path | None = None, n: int = 8):
    """n shapes evenly spread over the last cycle, projected on the x-y plane (the view of the
    microscope), each titled with its time in periods T. With fewer distinct snapshots in the
    last cycle than n, warns (UserWarning) and draws those it has. Returns the Figure (also
    written to ``out`` when given)."""
    if not traj.shape_t:
        raise ValueError("the trajectory holds no shape snapshots (run with snapshots on)")
    ts = np.asarray(traj.shape_t)
    P = _period(traj) or (ts[-1] - ts[0]) or 1.0
    have = last_cycle_snapshots(traj)
    if len(have) < n:
        import warnings
        warnings.warn(f"only {len(have)} distinct shape snapshot(s) in the last cycle, {n} asked for: "
                      f"run with a snapshot every {P / n:.3g} time units or less "
                      f"(bisolver run --snapshot-every)", UserWarning, stacklevel=2)
        pick = have
    else:
        targets = np.linspace(ts[have[0]], ts[have[-1]], n)
        pick = have[np.unique([np.argmin(np.abs(ts[have] - x)) for x in targets])]
    m = max(len(pick), 1)
    fig, axes = new_figure(1, m, figsize=(1.7 * m, 2.0), squeeze=False)
    for ax, i in zip(axes[0], pick):
        v = np.asarray(traj.shape_vertices[i])
        ax.scatter(v[:, 0], v[:, 1], s=1, c=v[:, 2], cmap="viridis")
        ax.set_aspect("equal")
        ax.set_xlim(-2, 2)
        ax.set_ylim(-2, 2)
        ax.set_axis_off()
        ax.set_title(f"t = {ts[i] / P:.2f} T", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, out)
