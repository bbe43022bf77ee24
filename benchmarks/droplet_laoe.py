"""Droplets against vesicles in LAOE: the paper's contrast (symmetric drops, no even harmonics).

Run:  python benchmarks/droplet_laoe.py [--cycles 8] [--quick] [--large] [--figure docs/droplet_vs_vesicle_laoe.png]
One thread, level 3, lambda = 1. Drops (drop units: Ca_d = mu eps0 a / gamma, De_d = mu a /
(gamma T)) on a grid of Ca_d and De_d; vesicles (nu 0.9, vesicle units) in each of the
paper's three regimes at De = 1; a drop runs at least 8 relaxation times. ``--large``: the drops
deform as much as the vesicles (|D| up to 0.39, beyond the steady breakup limit Ca_d 0.1225 for
part of each half cycle), on a mesh that follows the shape (``simulate(..., remesh=True)``).
For each run, on the last cycle: D_max, D_min, the asymmetry ||D_max| - |D_min|| (the paper's
symmetrical threshold is 0.01), the regime by the paper's rule, and the largest even harmonic of
N1 over the first (bisolver.fourier_modes). The figure shows D over the last two cycles and the
N1 spectra of a drop and a vesicle.
"""
from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ[_v] = "1"

import argparse   # noqa: E402
import time       # noqa: E402

import numpy as np   # noqa: E402

import bisolver   # noqa: E402
from bisolver.analysis.fourier import even_odd_ratio   # noqa: E402
from bisolver.analysis.regimes import analyse_regime   # noqa: E402


DROP_TAU = 35.0 / 16.0      # l = 2 relaxation time of a drop at lambda = 1, (2 lam + 3)(19 lam + 16)/(40 (lam + 1))
SMALL_DROPS = [(ca, de) for ca in (0.05, 0.1, 0.2) for de in (0.25, 1.0, 4.0)]
LARGE_DROPS = [(0.2, 0.1), (0.3, 0.1), (0.3, 0.25), (0.5, 0.25)]   # Ca_d, De_d: |D| 0.18-0.39 (docs/droplets.md)


def run(kind: str, Ca: float, De: float, cycles: int, remesh: bool = False):
    """The run and its CPU s; a drop runs at least 8 relaxation times, so that its start-up has died out
    (``remesh``: its mesh follows its shape)."""
    t0 = time.process_time()
    flow = bisolver.LAOE(Ca=Ca, De=De)
    if kind == "drop":
        cycles = max(cycles, int(np.ceil(8 * DROP_TAU * De)))
        tr = bisolver.simulate(bisolver.make_droplet(3), flow, lam=1.0, t_end=cycles / De, remesh=remesh)
    else:
        v = bisolver.make_vesicle(nu=0.9, level=3, shape="prolate", relax=True)
        tr = bisolver.simulate(v, flow, lam=1.0, t_end=cycles / De, tol=2e-4)
    return tr, time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cycles", type=int, default=8)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--large", action="store_true", help="drops as deformed as the vesicles, remeshed")
    ap.add_argument("--figure", default=None)
    a = ap.parse_args()
    drops = LARGE_DROPS if a.large else SMALL_DROPS
    vesicles = [(1.2, 1.0), (2.0, 1.0), (10.0, 1.0)]   # pulsating, reorienting, symmetrical (docs/phase_diagram_nu09.md)
    if a.quick:
        drops, vesicles = [(0.1, 1.0)], [(2.0, 1.0)]
    print("| particle | Ca | De | D_max | D_min | asymmetry | regime | even/odd N1 | steps | CPU s |\n|" + " --- |" * 10)
    keep = {}
    for kind, points in (("drop", drops), ("vesicle nu 0.9", vesicles)):
        for Ca, De in points:
            tr, cpu = run("drop" if kind == "drop" else "vesicle", Ca, De, a.cycles, remesh=a.large and kind == "drop")
            r = analyse_regime(tr, period=1 / De)
            eo = even_odd_ratio(bisolver.fourier_modes(tr, "N1", n=6, period=1 / De, n_cycles=2))
            print(f"| {kind} | {Ca:g} | {De:g} | {r.D_max:+.4f} | {r.D_min:+.4f} | {r.asymmetry:.4f} | {r.regime} "
                  f"| {eo:.4f} | {len(tr)} | {cpu:.0f} |", flush=True)
            keep[(kind, Ca, De)] = tr
    if a.figure:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        drop_keys = [k for k in keep if k[0] == "drop"]
        shown = (max(drop_keys, key=lambda k: abs(keep[k].D).max()) if a.large     # the most deformed drop
                 else next((k for k in drop_keys if k[1:] == (0.2, 1.0)), None))
        pick = ([shown] if shown else []) + \
            [k for k in keep if k[0] != "drop" and k[1:] in ((1.2, 1.0), (2.0, 1.0))]
        fig, ax = plt.subplots(1, 2, figsize=(11, 4))
        for k in pick:
            tr, De = keep[k], k[2]
            n = int(round(tr.t[-1] * De))
            sel = tr.t >= (n - 2) / De
            ax[0].plot(tr.t[sel] * De - (n - 2), tr.D[sel], label=f"{k[0]}, Ca {k[1]:g}, De {k[2]:g}")
            amp = bisolver.fourier_modes(tr, "N1", n=6, period=1 / De, n_cycles=2)
            ax[1].semilogy(np.arange(1, 7), amp / amp[0], "o-", label=f"{k[0]}, Ca {k[1]:g}")
        ax[0].set_xlabel("t / T (last two cycles)")
        ax[0].set_ylabel("D")
        ax[0].legend(fontsize=8)
        ax[1].set_xlabel("harmonic k of the flow frequency")
        ax[1].set_ylabel("|N1(k)| / |N1(1)|")
        ax[1].legend(fontsize=8)
        fig.suptitle("LAOE: a clean drop deforms symmetrically with odd harmonics only; a vesicle does not")
        fig.tight_layout()
        fig.savefig(a.figure, dpi=120)
        print(f"\nfigure: {a.figure}")


if __name__ == "__main__":
    main()
