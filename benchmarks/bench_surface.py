"""What surface accuracy costs: errors of H, [[f]]_b and W against the analytic spheroid, per level,
next to the time to compute them (median of repeats, one run, this machine).

    python benchmarks/bench_surface.py [--nu 0.8] [--levels 2 3 4 5]

Errors: H and f_b max and mean over vertices, f_b relative to max|f_b exact|; W relative.
"fit" = local quartic fits (default force), "var" = exact gradient of the Juelicher energy
divided by the vertex area (energy-consistent, used by the relaxation).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from bisolver.surface import curvature as C
from bisolver.surface import helfrich as Hf
from bisolver.surface import shapes as S
from bisolver.surface.mesh import icosphere


def timed(fn, *args, repeat=5, **kw):
    fn(*args, **kw)                     # warm caches (topology, stencils)
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args, **kw)
        ts.append(time.perf_counter() - t0)
    return out, 1e3 * float(np.median(ts))


def table(shape: str, nu: float, levels) -> list[str]:
    a, c = S.spheroid_semi_axes(nu, shape)
    Wex = S.spheroid_bending_energy(a, c)
    head = (f"| level | N | H max | H mean | f_b fit max | f_b fit mean | f_b var max | f_b var mean | W rel |"
            f" t_H ms | t_fb fit ms | t_W+grad ms |")
    lines = [f"{shape} spheroid, nu = {nu} (a = {a:.4f}, c = {c:.4f}, W/8pi = {Wex / 8 / np.pi:.5f})", "", head,
             "|" + "---|" * 12]
    rows = []
    for L in levels:
        v0, f = icosphere(L)
        v = v0 * np.array([a, a, c])
        t = S.spheroid_parameter(v, a, c)
        H, tH = timed(C.mean_curvature, v, f)
        fb, tf = timed(Hf.bending_force_density, v, f)
        (W, g), tW = timed(Hf.energy_and_gradient, v, f)
        fv = g / C.vertex_area_weights(v, f)[:, None]
        fex = S.spheroid_bending_force(v, a, c)
        sc = np.abs(fex).max()
        eH = np.abs(H - S.spheroid_H(t, a, c))
        ef = np.linalg.norm(fb - fex, axis=1) / sc
        ev = np.linalg.norm(fv - fex, axis=1) / sc
        r = [eH.max(), eH.mean(), ef.max(), ef.mean(), ev.max(), ev.mean(), abs(W - Wex) / Wex]
        rows.append(r)
        lines.append(f"| {L} | {len(v)} | " + " | ".join(f"{x:.2e}" for x in r) + f" | {tH:.1f} | {tf:.1f} | {tW:.1f} |")
    rows = np.array(rows)
    orders = np.log2(rows[:-1] / rows[1:])
    for k in range(len(orders)):
        lines.append(f"| order {levels[k]}->{levels[k + 1]} | | " + " | ".join(f"{x:.2f}" for x in orders[k]) + " | | | |")
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nu", type=float, default=0.8)
    p.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4, 5])
    args = p.parse_args()
    for shape in ("prolate", "oblate"):
        print("\n".join(table(shape, args.nu, args.levels)))
        print()


if __name__ == "__main__":
    main()
