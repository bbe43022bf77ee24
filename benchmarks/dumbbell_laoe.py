"""Dumbbells in LAOE: nu = 0.69 at De = 1.2, one cycle at Ca = 52.5 and Ca = 20 (issue 19).

Run: ``python benchmarks/dumbbell_laoe.py [--runs DIR] [--ca 20 52.5] [--cycles 1] [--figure docs/dumbbell_laoe.png]``

The experiments (Kumar et al. 2020, quoted by the paper) see an asymmetric dumbbell form within
a cycle at Ca = 52.5 and not at Ca = 20. Each run: the level-4 equilibrium prolate sampled on
level 3 (``make_vesicle(relax_level=4)``), one end lengthened by the seed of
``dumbbell_critical_ca.seeded`` (eps 0.02, asymmetry 0.005), lambda = 1, remeshed, tol 1e-3,
snapshots every T/32. Printed per run: D range, the largest |end asymmetry| (V+ - V-)/(V+ + V-)
over the rows, and over the snapshots the smallest waist ratio (``waist_ratio``).
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import bisolver

from dumbbell_critical_ca import seeded   # (run from benchmarks/ or with it on sys.path)

NU, DE = 0.69, 1.2


def waist_ratio(v: np.ndarray, f: np.ndarray, planes: int = 30) -> float:
    """Smallest cross-section radius over the middle 60 % of the long axis over the largest:
    the mesh cut by ``planes`` planes normal to its long axis (edge crossings, exact for the
    polyhedron), a cut's radius its largest distance from the axis. About 0.8 for a spheroid,
    0.73 for the resting nu = 0.69 peanut, small for a dumbbell's neck or thread."""
    c = v - v.mean(axis=0)
    axis = np.linalg.eigh(c.T @ c)[1][:, -1]
    s = c @ axis
    r_all = c - np.outer(s, axis)
    e = np.unique(np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1), axis=0)
    a, b = e[:, 0], e[:, 1]
    R = []
    for s0 in np.linspace(s.min(), s.max(), planes + 2)[1:-1]:
        cross = (s[a] - s0) * (s[b] - s0) < 0
        lam = (s0 - s[a[cross]]) / (s[b[cross]] - s[a[cross]])
        pts = r_all[a[cross]] + lam[:, None] * (r_all[b[cross]] - r_all[a[cross]])
        R.append(np.linalg.norm(pts, axis=1).max())
    R = np.array(R)
    middle = R[int(0.2 * planes):int(np.ceil(0.8 * planes))]
    return float(middle.min() / R.max())


def figure(trajs: dict, path: Path) -> None:
    """xy silhouettes (top view) of each run at five phases of its first cycle."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PolyCollection
    from bisolver.surface.asymmetry import end_asymmetry
    phases = (0.0, 0.25, 0.35, 0.45, 0.6)
    fig, axes = plt.subplots(len(trajs), len(phases), figsize=(2.4 * len(phases), 2.6 * len(trajs)), squeeze=False)
    for r, (Ca, tr) in enumerate(trajs.items()):
        st = np.asarray(tr.shape_t)
        for j, ph in enumerate(phases):
            k = int(np.argmin(np.abs(st - ph / DE)))
            v, f = tr.shape(k).vertices, tr.shape(k).faces
            up = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])[:, 2] > 0
            ax = axes[r, j]
            ax.add_collection(PolyCollection(v[f[up]][:, :, :2], facecolors="#9ecae1", edgecolors="none"))
            ax.set_xlim(-3, 3)
            ax.set_ylim(-3, 3)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"Ca {Ca:g}, t/T = {st[k] * DE:.2f}\nasymmetry {end_asymmetry(v, f):+.2f}, "
                         f"waist {waist_ratio(v, f):.2f}", fontsize=8)
    fig.suptitle(f"nu {NU} in LAOE, De {DE} (top view)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=Path, default=Path("dumbbell_laoe_runs"))
    p.add_argument("--ca", type=float, nargs="+", default=[20.0, 52.5])
    p.add_argument("--cycles", type=float, default=1.0)
    p.add_argument("--figure", type=Path, default=None, help="write the silhouettes here (PNG)")
    a = p.parse_args(argv)
    a.runs.mkdir(parents=True, exist_ok=True)
    print(f"nu {NU}, LAOE De {DE}, {a.cycles:g} cycle(s), level 3 remeshed, tol 1e-3")
    print(f"{'Ca':>6} {'t end':>6} {'D min':>7} {'D max':>7} {'max|asym|':>9} {'min waist':>9} {'N max':>6} "
          f"{'steps':>6} {'rej':>5} {'CPU s':>6}")
    trajs = {}
    for Ca in a.ca:
        out = a.runs / f"dumbbell_ca{Ca:g}.h5"
        cpu = float("nan")
        if not out.exists():
            v = seeded(bisolver.make_vesicle(nu=NU, level=3, relax_level=4), 0.02)
            c0 = time.process_time()
            try:
                bisolver.simulate(v, bisolver.LAOE(Ca=Ca, De=DE), t_end=a.cycles / DE, tol=1e-3, remesh=True,
                                  output=out, snapshot_every=1 / (32 * DE))
            except bisolver.SimulationError as exc:
                print(f"Ca {Ca:g}: stopped ({exc})")
            cpu = time.process_time() - c0
            out.with_suffix(".cpu").write_text(f"{cpu:.1f}\n")
        elif out.with_suffix(".cpu").exists():
            cpu = float(out.with_suffix(".cpu").read_text())
        tr = bisolver.Trajectory.from_hdf5(out)
        trajs[Ca] = tr
        necks = [waist_ratio(tr.shape(k).vertices, tr.shape(k).faces) for k in range(len(tr.shape_t))]
        asym = float(np.nanmax(np.abs(tr.asymmetry)))
        n_max = int(tr.remesh.n_after.max()) if len(tr.remesh) else len(tr.final_vertices)
        print(f"{Ca:6.1f} {tr.t[-1]:6.3f} {tr.D.min():+7.3f} {tr.D.max():+7.3f} {asym:9.3f} {min(necks):9.3f} "
              f"{n_max:6d} {tr.attrs.get('steps', 0):6d} {tr.attrs.get('rejected_steps', 0):5d} {cpu:6.0f}")

    if a.figure is not None:
        figure(trajs, a.figure)


if __name__ == "__main__":
    main()
