"""How far delta_a0 must fall for a tubular vesicle to prefer the oblate branch (ADE; docs/ade.md).

The paper conjectures that the negative tension of LAOE's compressions lowers the preferred area
difference delta_a0 of a tube (nu about 0.64) until the ADE model turns it oblate. This prints, for
each ADE strength alpha_bar: the Helfrich energies and area differences of the prolate (tube) and
the oblate branch of the independent axisymmetric minimiser (tests/axisym_reference.py), the
delta_a0 at which the two relaxed ADE branches have equal energy (brentq on their difference), the
frozen-shape estimate of it (the Helfrich shapes with their Delta a kept,
x = (Da_p + Da_o) / 2 + (W_p - W_o) / (16 pi^2 alpha (Da_p - Da_o))), and that delta_a0 against the
tube's own Delta a. No mesh: on a fixed mesh the tube's ADE descent at these delta_a0 is not
reliable (docs/ade.md).

Run: python benchmarks/ade_crossover.py [--nu 0.64] [--alphas 1,2,4]
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import axisym_reference as ref  # noqa: E402


def reduced(shape: ref.AxisymShape) -> float:
    """W / 8 pi kappa."""
    return shape.energy / (8 * np.pi)


def crossover(nu: float, alpha: float, lo: float, hi: float) -> tuple[float, int]:
    """delta_a0 where the relaxed prolate and oblate ADE branches have equal energy, and the
    number of energy pairs it took."""
    calls = [0]

    def gap(da0: float) -> float:
        calls[0] += 1
        return ref.equilibrium(nu, "prolate", ade=(alpha, da0)).energy - ref.equilibrium(nu, "oblate", ade=(alpha, da0)).energy

    return brentq(gap, lo, hi, xtol=1e-5), calls[0]


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nu", type=float, default=0.64)
    p.add_argument("--alphas", default="1,2,4", help="ADE strengths alpha_bar, comma-separated")
    a = p.parse_args(argv)
    if not 0.5 <= a.nu < 1.0:
        p.error(f"--nu must be in [0.5, 1), got {a.nu}")
    try:
        alphas = [float(x) for x in a.alphas.split(",")]
    except ValueError:
        alphas = [float("nan")]
    if any(not (np.isfinite(x) and x > 0) for x in alphas):
        p.error(f"--alphas must be numbers > 0, comma-separated, got {a.alphas!r}")
    pro, obl = ref.equilibrium(a.nu, "prolate"), ref.equilibrium(a.nu, "oblate")
    print(f"nu {a.nu:g}, Helfrich (reference): prolate W/8pi {reduced(pro):.5f}, Delta a {pro.area_difference:.4f}; "
          f"oblate W/8pi {reduced(obl):.5f}, Delta a {obl.area_difference:.4f}\n")
    print("| alpha_bar | crossover delta_a0 | frozen-shape estimate | below the tube's Delta a | relative | energy pairs | CPU s |")
    print("|---|---|---|---|---|---|---|")
    dp, do = pro.area_difference, obl.area_difference
    for alpha in alphas:
        t0 = time.process_time()
        x, n = crossover(a.nu, alpha, do, dp)
        frozen = (dp + do) / 2 + (pro.energy - obl.energy) / (16 * np.pi ** 2 * alpha * (dp - do))
        print(f"| {alpha:g} | {x:.4f} | {frozen:.4f} | {dp - x:.4f} | {(dp - x) / dp:.1%} | {n} | "
              f"{time.process_time() - t0:.0f} |", flush=True)


if __name__ == "__main__":
    main()
