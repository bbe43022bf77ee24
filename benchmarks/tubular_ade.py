"""The paper's tubular vesicles in LAOE with area-difference elasticity (docs/ade.md, issue 22 item 6).

Run: ``python benchmarks/tubular_ade.py [--runs DIR] [--alpha 4] [--des 17.7,8.9,4.7] [--delta-a0 X]
[--rest-time T] [--figure F]``

The case of ``tubular_laoe.py`` (nu = 0.64, Ca = 21.3, three cycles, lambda = 1, level 3 remeshed
from the level-4 equilibrium, tol 2e-4), run twice per De: with Helfrich bending alone and with
ADE of strength ``--alpha`` whose delta_a0 is the resting tube's own Delta a, so that the start is
an equilibrium of both models. The paper conjectures that the compressional half cycles turn the
tube oblate over cycles at De 8.9 and 4.7 and not at 17.7 (through a delta_a0 lowered by the
negative tension, which is not modelled here: delta_a0 stays a constant of the membrane).
``--delta-a0 X`` gives the ADE runs delta_a0 = X instead, from the same resting (Helfrich) tube:
a delta_a0 already lowered, below the tube-to-oblate crossover (``ade_crossover.py``), asks
whether the compressions carry the tube over to the oblate branch; ``--rest-time T`` adds the
same ADE tube without flow for a time T (vesicle units), the control.

Printed per run and cycle: the D range, D at the cycle's end, the area difference Delta a and the
prolateness P at the cycle's end, P = prod(2 g_i - g_j - g_k) / (2 (sum g_i^2 - sum g_i g_j)^1.5)
of the eigenvalues g of the surface's gyration tensor (+1 for any prolate body of revolution, -1 for
any oblate one, between for three unequal axes), and per run
the steps, rejected steps, remeshes and CPU seconds. Runs already in ``--runs`` are read, not
repeated.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import bisolver
from bisolver.dynamics.flows import NoFlow
from bisolver.surface.geometry import vertex_areas

NU, CA, CYCLES, LEVEL, TOL = 0.64, 21.3, 3, 3, 2e-4


def prolateness(v: np.ndarray, f: np.ndarray) -> float:
    """P in [-1, 1] of the area-weighted gyration tensor: +1 prolate, -1 oblate (of revolution)."""
    w = vertex_areas(v, f)
    x = v - (w[:, None] * v).sum(axis=0) / w.sum()
    g = np.linalg.eigvalsh((w[:, None, None] * x[:, :, None] * x[:, None, :]).sum(axis=0) / w.sum())
    num = np.prod([2 * g[i] - g[(i + 1) % 3] - g[(i + 2) % 3] for i in range(3)])
    den = 2 * (np.sum(g * g) - g[0] * g[1] - g[0] * g[2] - g[1] * g[2]) ** 1.5
    return float(num / den)


def start_shape(alpha: float, delta_a0: float | None = None) -> bisolver.Vesicle:
    """The resting tube (level-4 equilibrium on level 3); with alpha > 0, ADE with ``delta_a0``
    (None: its own Delta a)."""
    v = bisolver.make_vesicle(NU, level=LEVEL, shape="prolate", relax=True, relax_level=LEVEL + 1)
    if alpha > 0:
        v = bisolver.Vesicle(v.vertices, v.faces, bisolver.ADE(alpha, v.area_difference() if delta_a0 is None
                                                              else delta_a0))
    return v


def run(De: float, alpha: float, out: Path, delta_a0: float | None = None,
        rest_time: float | None = None) -> tuple[bisolver.Trajectory, float]:
    """The run (read from ``out`` if it is there); returns it and its CPU seconds (nan if read).
    ``rest_time``: no flow for that long (De then only sets the snapshot interval)."""
    if out.exists():
        return bisolver.Trajectory.from_hdf5(out), float("nan")
    v = start_shape(alpha, delta_a0)
    flow = NoFlow() if rest_time is not None else bisolver.LAOE(Ca=CA, De=De)
    t0 = time.process_time()
    try:
        bisolver.simulate(v, flow, t_end=rest_time if rest_time is not None else CYCLES / De, tol=TOL, remesh=True,
                          snapshot_every=1.0 / (16 * De), output=out)
    except bisolver.SimulationError as exc:
        print(f"  De {De} alpha {alpha}: stopped, {exc}")
    return bisolver.Trajectory.from_hdf5(out), time.process_time() - t0


def cycle_rows(traj: bisolver.Trajectory, De: float) -> list[dict]:
    T, t, D = 1.0 / De, traj.t, traj.D
    rows = []
    for c in range(CYCLES):
        m = (t >= c * T - 1e-12) & (t <= (c + 1) * T + 1e-12)
        if not m.any() or t[-1] < (c + 1) * T - 1e-9:
            break
        k = int(np.argmin(np.abs(np.asarray(traj.shape_t) - (c + 1) * T)))
        s = traj.shape(k)
        rows.append({"cycle": c + 1, "D_min": float(D[m].min()), "D_max": float(D[m].max()),
                     "D_end": float(D[int(np.argmin(np.abs(t - (c + 1) * T)))]),
                     "Da_end": bisolver.Vesicle(s.vertices, s.faces).area_difference(),
                     "P_end": prolateness(s.vertices, s.faces)})
    return rows


def figure(runs: dict[tuple[float, float], bisolver.Trajectory], path: Path, delta_a0: float | None = None) -> None:
    """D(t/T) of each De, Helfrich and ADE overlaid, the cycle ends marked."""
    from bisolver.analysis.plots import new_figure, save_figure
    des = sorted({De for De, _ in runs}, reverse=True)
    fig, axes = new_figure(figsize=(4 * len(des), 3), ncols=len(des))
    for ax, De in zip(np.atleast_1d(axes), des):
        for (d, alpha), traj in runs.items():
            if d == De:
                ax.plot(traj.t * De, traj.D, lw=1.0, label="Helfrich" if alpha == 0 else f"ADE alpha {alpha:g}"
                        + ("" if delta_a0 is None else f", delta_a0 {delta_a0:g}"))
        ax.axhline(0, color="0.8", lw=0.5)
        for c in range(1, CYCLES + 1):
            ax.axvline(c, color="0.85", lw=0.5)
        ax.set_xlabel("t / T")
        ax.set_ylabel("D")
        ax.set_title(f"nu {NU}, Ca {CA}, De {De:g}", fontsize=9)
        ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)
    print(f"figure: {path}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=Path, default=Path("tubular_ade_runs"), help="directory of the runs (made if absent)")
    p.add_argument("--alpha", type=float, default=4.0, help="ADE alpha_bar (default 4, the upper end for bilayers)")
    p.add_argument("--des", default="17.7,8.9,4.7", help="Deborah numbers, comma-separated")
    p.add_argument("--delta-a0", type=float, default=None, help="delta_a0 of the ADE runs (default: the resting tube's own Delta a)")
    p.add_argument("--rest-time", type=float, default=None, help="also the ADE tube without flow for this long (vesicle units)")
    p.add_argument("--figure", type=Path, default=None, help="write D(t/T) of the runs here (PNG)")
    a = p.parse_args(argv)
    if a.delta_a0 is not None and not (np.isfinite(a.delta_a0) and a.delta_a0 > 0):
        p.error(f"--delta-a0 must be a number > 0, got {a.delta_a0}")
    if a.rest_time is not None and not (np.isfinite(a.rest_time) and a.rest_time > 0):
        p.error(f"--rest-time must be a number > 0, got {a.rest_time}")
    a.runs.mkdir(parents=True, exist_ok=True)
    rest = start_shape(0.0)
    print(f"resting tube: Delta a {rest.area_difference():.4f}, P {prolateness(rest.vertices, rest.faces):+.3f}"
          + (f"; ADE runs with delta_a0 {a.delta_a0:g}" if a.delta_a0 is not None else "") + "\n")
    print("| De | membrane | cycle | D min | D max | D at the end | Delta a at the end | P at the end |")
    print("|---|---|---|---|---|---|---|---|")
    tag = "" if a.delta_a0 is None else f"_da0{a.delta_a0:g}"
    cases = [(float(x), alpha, None) for x in a.des.split(",") for alpha in (0.0, a.alpha)]
    if a.rest_time is not None:
        cases.append((CYCLES / a.rest_time, a.alpha, a.rest_time))   # three "cycles" of rest_time / 3
    notes, runs = [], {}
    for De, alpha, rest_time in cases:
        name = "Helfrich" if alpha == 0 else f"ADE alpha {alpha:g}"
        label = f"{De:g}" if rest_time is None else f"no flow, t {rest_time:g}"
        out = a.runs / (f"tube_De{De:g}_alpha{alpha:g}{tag if alpha else ''}.h5" if rest_time is None
                        else f"tube_rest{rest_time:g}_alpha{alpha:g}{tag}.h5")
        traj, cpu = run(De, alpha, out, a.delta_a0 if alpha else None, rest_time)
        if rest_time is None:
            runs[(De, alpha)] = traj
        for r in cycle_rows(traj, De):
            print(f"| {label} | {name} | {r['cycle']} | {r['D_min']:+.3f} | {r['D_max']:+.3f} | {r['D_end']:+.3f} "
                  f"| {r['Da_end']:.4f} | {r['P_end']:+.3f} |", flush=True)
        at = traj.attrs
        notes.append(f"{label} {name}: t_end reached {traj.t[-1] * De:.2f} of {CYCLES} cycles, {at.get('steps')} steps "
                     f"({at.get('rejected_steps')} rejected), {len(traj.remesh)} remeshes, CPU {cpu:.0f} s")
    print("\n" + "\n".join(notes))
    if a.figure is not None:
        figure(runs, a.figure, a.delta_a0)


if __name__ == "__main__":
    main()
