"""The paper's tubular vesicles in LAOE: nu = 0.64, Ca = 21.3, De = 17.7, 8.9 and 4.7, three cycles.

Run: ``python benchmarks/tubular_laoe.py [--runs DIR] [--level 3] [--tol 2e-4] [--figure docs/tubular_nu064.png]``

Each case is a ``bisolver run --nu 0.64 --ca 21.3 --de De --cycles 3 --level 3 --remesh`` (the
equilibrium prolate, long axis along x, lambda = 1); runs already in ``--runs`` are read, not
repeated. Printed per case and cycle: the D range, D at the end of the cycle, the largest area
fraction of the membrane that is concave (mean curvature H < 0 in the curvature fits, sampled at
the T/16 snapshots: buckles and wrinkles are concave; the resting tube's waist is not), the
smallest mesh angle, and per run the steps, rejected steps, remeshes and CPU seconds. The figure
shows D(t/T) of the three runs and their xy silhouettes over the first cycle, concave regions in
red. docs/solver.md ('Tubular vesicles') compares these with what the paper reports.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import bisolver
from bisolver.surface.curvature import fitted_curvature
from bisolver.surface.geometry import vertex_areas

CASES = (17.7, 8.9, 4.7)
NU, CA, CYCLES = 0.64, 21.3, 3


def run_case(De: float, out: Path, level: int, tol: float) -> None:
    """``bisolver run`` for one case (a SimulationError keeps the run up to its last checkpoint)."""
    from bisolver.commands.cli import main as bisolver_cli
    bisolver_cli(["run", "--nu", str(NU), "--ca", str(CA), "--de", str(De), "--cycles", str(CYCLES),
                  "--level", str(level), "--tol", str(tol), "--remesh", "--no-progress", "--out", str(out)])


def concave_fraction(v: np.ndarray, f: np.ndarray) -> float:
    """Area fraction of the membrane with H < 0 (concave: buckles, wrinkles, a neck)."""
    H = fitted_curvature(v, f).H
    w = vertex_areas(v, f)
    return float(w[H < 0].sum() / w.sum())


def cycle_table(traj: bisolver.Trajectory, De: float) -> list[dict]:
    t, D = traj.t, traj.D
    T = 1.0 / De
    snaps = [(ts, traj.shape(k)) for k, ts in enumerate(traj.shape_t)]
    rows = []
    for c in range(CYCLES):
        m = (t >= c * T - 1e-12) & (t <= (c + 1) * T + 1e-12)
        if not m.any():
            break   # the run stopped before this cycle
        end = int(np.argmin(np.abs(t - (c + 1) * T)))
        conc = [concave_fraction(s.vertices, s.faces) for ts, s in snaps if c * T - 1e-9 <= ts <= (c + 1) * T + 1e-9]
        rows.append({"cycle": c + 1, "D_min": float(D[m].min()), "D_max": float(D[m].max()), "D_end": float(D[end]),
                     "concave_max": max(conc) if conc else float("nan"),
                     "min_angle": float(np.nanmin(traj.min_angle_deg[m]))})
    return rows


def figure(trajs: dict[float, bisolver.Trajectory], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection

    phases = (0.0, 0.25, 0.5, 0.75, 1.0)
    fig = plt.figure(figsize=(12, 2.6 * len(trajs)))
    gs = fig.add_gridspec(len(trajs), 1 + len(phases), width_ratios=[2.2] + [1] * len(phases))
    for r, (De, traj) in enumerate(trajs.items()):
        ax = fig.add_subplot(gs[r, 0])
        ax.plot(traj.t * De, traj.D, lw=1.2, label="D")
        ax.plot(traj.t * De, traj.Ca_x / CA * 0.5, lw=0.8, color="0.6", label=r"$0.5\,Ca_x/Ca$")
        ax.axhline(0, color="0.8", lw=0.5)
        ax.set_xlabel("t / T")
        ax.set_ylabel("D")
        ax.set_title(f"nu {NU}, Ca {CA}, De {De}", fontsize=9)
        if r == 0:
            ax.legend(fontsize=7, loc="lower right")
        st = np.asarray(traj.shape_t)
        for j, ph in enumerate(phases):
            k = int(np.argmin(np.abs(st - ph / De)))
            s = traj.shape(k)
            v, f = s.vertices, s.faces
            H = fitted_curvature(v, f).H
            nz = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])[:, 2]
            order = np.argsort(v[f].mean(axis=1)[:, 2])          # back to front along z
            concave = H[f].mean(axis=1) < 0
            colors = np.where(concave, "#d62728", "#9ecae1")[order]
            keep = (nz[order] > 0)                              # the triangles facing the camera (+z)
            axs = fig.add_subplot(gs[r, 1 + j])
            axs.add_collection(PolyCollection(v[f[order][keep]][:, :, :2], facecolors=colors[keep],
                                              edgecolors="none"))
            axs.set_xlim(-2.2, 2.2)
            axs.set_ylim(-2.2, 2.2)
            axs.set_aspect("equal")
            axs.set_xticks([])
            axs.set_yticks([])
            axs.set_title(f"t/T = {st[k] * De:.2f}", fontsize=8)
    fig.suptitle("Tubular vesicles in LAOE (top view; red: concave, H < 0)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=Path, default=Path("tubular_runs"), help="directory of the runs (made if absent)")
    p.add_argument("--level", type=int, default=3)
    p.add_argument("--tol", type=float, default=2e-4)
    p.add_argument("--figure", type=Path, default=None, help="write the figure here (PNG)")
    a = p.parse_args(argv)
    a.runs.mkdir(parents=True, exist_ok=True)
    trajs = {}
    print(f"{'De':>5} {'cycle':>5} {'D min':>7} {'D max':>7} {'D end':>7} {'concave':>8} {'min ang':>8}")
    for De in CASES:
        out = a.runs / f"tube_De{De}.h5"
        if not out.exists():
            run_case(De, out, a.level, a.tol)
        traj = bisolver.Trajectory.from_hdf5(out)
        trajs[De] = traj
        for row in cycle_table(traj, De):
            print(f"{De:5.1f} {row['cycle']:5d} {row['D_min']:+7.3f} {row['D_max']:+7.3f} {row['D_end']:+7.3f} "
                  f"{row['concave_max']:8.3f} {row['min_angle']:8.1f}")
        at = traj.attrs
        print(f"      run: {at.get('steps')} steps, {at.get('rejected_steps')} rejected, {len(traj.remesh)} remeshes, "
              f"N {int(traj.remesh.n_after.min()) if len(traj.remesh) else '-'}..."
              f"{int(traj.remesh.n_after.max()) if len(traj.remesh) else '-'}, "
              f"per-step dA/dV <= {traj.step_conservation()[0]:.1e}/{traj.step_conservation()[1]:.1e}")
    if a.figure is not None:
        figure(trajs, a.figure)


if __name__ == "__main__":
    main()
