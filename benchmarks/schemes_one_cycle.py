"""The time schemes on one strong LAOE cycle against a tight sbdf2 reference (docs/solver.md).

Run: ``python benchmarks/schemes_one_cycle.py``

nu = 0.85 (equilibrium prolate), level 3, LAOE Ca = 28.8, De = 6.4, lambda = 1, one cycle
(t = 1/6.4). Reference: sbdf2 at tol 4e-5. Printed per scheme and tolerance: steps (rejected),
the largest |D - D_ref| over the cycle and the largest |N1 - N1_ref| over the largest |N1_ref|
(both interpolated onto the reference's times), and the CPU seconds.
"""
from __future__ import annotations

import time

import numpy as np

import bisolver

CASES = (("sbdf2", 2e-4), ("sbdf2", 1e-3), ("semi-implicit", 2e-4))


def run(v: bisolver.Vesicle, scheme: str, tol: float) -> tuple[bisolver.Trajectory, float]:
    c0 = time.process_time()
    traj = bisolver.simulate(v, bisolver.LAOE(Ca=28.8, De=6.4), t_end=1 / 6.4, scheme=scheme, tol=tol)
    return traj, time.process_time() - c0


def main() -> None:
    v = bisolver.make_vesicle(nu=0.85, level=3)
    ref, ref_cpu = run(v, "sbdf2", 4e-5)
    print(f"reference sbdf2 tol 4e-5: {ref.attrs['steps']} steps ({ref.attrs['rejected_steps']} rejected), "
          f"{ref_cpu:.0f} s CPU")
    print("| scheme | tol | steps (rejected) | max abs D error | max N1 error / max abs N1 | CPU s |")
    print("|---|---|---|---|---|---|")
    scale = np.abs(ref.N1).max()
    for scheme, tol in CASES:
        tr, cpu = run(v, scheme, tol)
        dD = np.abs(np.interp(ref.t, tr.t, tr.D) - ref.D).max()
        dN1 = np.abs(np.interp(ref.t, tr.t, tr.N1) - ref.N1).max() / scale
        print(f"| {scheme} | {tol:g} | {tr.attrs['steps']} ({tr.attrs['rejected_steps']}) | {dD:.3f} | "
              f"{100 * dN1:.1f} % | {cpu:.0f} |")


if __name__ == "__main__":
    main()
