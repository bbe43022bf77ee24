"""Phase boundaries of the BI solver at nu = 0.8, lambda = 1 by bisection in Ca at fixed De.

Compares the located Ca/De of the pulsating/reorienting and reorienting/symmetrical boundaries
with the paper's BI lines (Ca = 2 De and Ca = 3.33 De) and with Eqs. CaDe1/CaDe2 evaluated with
D0 (largest D_max) from the runs; writes docs/phase_diagram_nu08.md and .png.

    python benchmarks/phase_boundaries_nu08.py [--de 1] [--level 2] [--cycles 3] [--tol 1e-3] [--rel-tol 0.15] [--bracket 1,6]
        [--settle-blocks 4 --settle-cycles 5]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from bisolver.analysis.boundaries import RunConfig, locate_boundaries
from bisolver.analysis.quasispherical import phase_boundaries

DOCS = Path(__file__).resolve().parents[1] / "docs"
PAPER = (2.0, 3.33)   # paper's BI boundaries at nu = 0.8: Ca/De
NOTES_MARKER = "<!-- notes: text from here on is kept when the tables are regenerated -->"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nu", type=float, default=0.8)
    ap.add_argument("--lam", type=float, default=1.0)
    ap.add_argument("--de", default="1", help="comma-separated De values")
    ap.add_argument("--level", type=int, default=2)
    ap.add_argument("--cycles", type=float, default=3.0)
    ap.add_argument("--tol", type=float, default=1e-3)
    ap.add_argument("--rel-tol", type=float, default=0.15)
    ap.add_argument("--settle-blocks", type=int, default=0,
                    help="after --cycles, up to this many blocks with the slow mode extrapolated (analysis.settle)")
    ap.add_argument("--settle-cycles", type=int, default=5, help="flow periods per settle block")
    ap.add_argument("--bracket", default="1,6", help="Ca/De of the start bracket (pulsating, symmetrical)")
    ap.add_argument("--out", default=str(DOCS / "phase_diagram_nu08"))
    args = ap.parse_args()
    paper = PAPER if (abs(args.nu - 0.8) < 1e-9 and args.lam == 1.0) else (float("nan"), float("nan"))
    cfg = RunConfig(level=args.level, cycles=args.cycles, tol=args.tol, settle_blocks=args.settle_blocks,
                    settle_cycles=args.settle_cycles)
    results = []
    t0 = time.perf_counter()
    lo, hi = (float(x) for x in args.bracket.split(","))
    for De in [float(x) for x in args.de.split(",")]:
        results.append(locate_boundaries(args.nu, args.lam, De, lo * De, hi * De, args.rel_tol, cfg,
                                          log=lambda s: print(s, flush=True)))   # visible when redirected
    wall = time.perf_counter() - t0
    D0 = max(r.D0 for r in results)
    th1, th2 = phase_boundaries(float(np.clip(D0, 1e-3, 0.999)), args.lam)
    lines = [f"# Phase boundaries of the BI solver, nu = {args.nu}, lambda = {args.lam}", "",
             f"Bisection in Ca at fixed De (`bisolver.analysis.boundaries.locate_boundaries`), level {args.level}, "
             f"{args.cycles:g} cycles per run"
             + (f" then up to {args.settle_blocks} blocks of {args.settle_cycles} with the slow mode extrapolated "
                f"(`analysis.settle`)" if args.settle_blocks else "")
             + f", step tolerance {args.tol:g}, bracket ratio < 1 + {args.rel_tol:g}; "
             f"{sum(len(r.evaluations) for r in results)} runs in {wall:.0f} s. Regenerate: "
             f"`python benchmarks/phase_boundaries_nu08.py`.", "",
             f"Eqs. CaDe1/CaDe2 with D0 = {D0:.3f} (largest D_max of the runs): Ca/De = {th1:.2f} and {th2:.2f}.", "",
             "| De | boundary | Ca bracket | Ca/De | paper Ca/De | dev. from paper | Eq. Ca/De | dev. from Eq. |",
             "|---|---|---|---|---|---|---|---|"]
    for r in results:
        for name, b, s, paper_s, th in (("pulsating/reorienting", r.pulsating_reorienting, r.slope1, paper[0], th1),
                                        ("reorienting/symmetrical", r.reorienting_symmetrical, r.slope2, paper[1], th2)):
            if b is None:
                lines.append(f"| {r.De:g} | {name} | not bracketed | | {paper_s:g} | | {th:.2f} | |")
                continue
            if r.failed and b[1] / b[0] - 1 > args.rel_tol:
                name += f" (bisection stopped: runs at Ca = {', '.join(f'{c:.3g}' for c in r.failed)} failed)"
            dev = f"{100 * (s / paper_s - 1):+.0f}%" if np.isfinite(paper_s) else "(no paper line)"
            lines.append(f"| {r.De:g} | {name} | {b[0]:.3g} - {b[1]:.3g} | {s:.3g} | {paper_s:g} | "
                         f"{dev} | {th:.2f} | {100 * (s / th - 1):+.0f}% |")
    lines += ["", "Runs:", "", "| De | Ca | regime | D_min | D_max | limit cycle | wall s |", "|---|---|---|---|---|---|---|"]
    for r in results:
        for e in sorted(r.evaluations, key=lambda e: e["Ca"]):
            lines.append(f"| {e['De']:g} | {e['Ca']:.3g} | {e['regime']} | {e['D_min']:+.3f} | {e['D_max']:+.3f} | "
                         f"{e['converged']} | {e['wall_s']:.0f} |")
    out = Path(args.out)
    if out.suffix in (".md", ".png", ".json"):
        out = out.with_suffix("")
    md = out.parent / f"{out.name}.md"   # (not with_suffix: "--out pd_tol2.5e-5" would lose ".5e-5")
    kept = ""
    if md.exists() and NOTES_MARKER in md.read_text():   # hand-written notes survive a rerun
        old = md.read_text()
        kept = "\n" + old[old.index(NOTES_MARKER):]
    md.write_text("\n".join(lines) + "\n" + kept)
    # runs of the docs' diagrams are kept in data/runs/; any other --out gets its JSON beside it
    runs_dir = Path(__file__).resolve().parents[1] / "data" / "runs" if out.resolve().parent == DOCS else out.parent
    (runs_dir / f"{out.name.replace('phase_diagram', 'phase_boundaries')}.json").write_text(
        json.dumps([r.evaluations for r in results], indent=1, default=str))

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(5, 4))
    style = {"symmetrical": ("o", "tab:blue"), "reorienting": ("s", "tab:orange"), "pulsating": ("^", "tab:green"),
             "failed": ("x", "tab:red")}
    for r in results:
        for e in r.evaluations:
            m, c = style[e["regime"]]
            if e["regime"] == "failed":   # an unfilled "x" would be invisible
                ax.scatter(e["De"], e["Ca"], marker=m, color=c)
            else:
                ax.scatter(e["De"], e["Ca"], marker=m, color=c if e["converged"] else "none", edgecolors=c)
    de = np.linspace(0, max(r.De for r in results) * 1.3, 20)
    if np.isfinite(paper[0]):
        ax.plot(de, paper[0] * de, "g:", label="paper BI: Ca = 2 De")
        ax.plot(de, paper[1] * de, "b:", label="paper BI: Ca = 3.33 De")
    ax.plot(de, th1 * de, "k--", lw=1, label=f"Eq. CaDe1 ({th1:.2f})")
    ax.plot(de, th2 * de, "k-", lw=1, label=f"Eq. CaDe2 ({th2:.2f})")
    for m, (mk, c) in style.items():
        ax.scatter([], [], marker=mk, color=c, label=m)
    ax.set_xlabel("De"); ax.set_ylabel("Ca"); ax.legend(fontsize=7)
    ax.set_title(f"BI level {args.level}, nu = {args.nu}, lambda = {args.lam} (open: no limit cycle)", fontsize=8)
    fig.tight_layout()
    fig.savefig(out.parent / f"{out.name}.png", dpi=110)
    print("\n".join(lines))


if __name__ == "__main__":
    main()
