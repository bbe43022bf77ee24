"""Asymmetry | |D_max| - |D_min| | on the settled limit cycle near the reorienting/symmetrical line.

Each point: a relaxed nu = 0.8 prolate vesicle (level 3) from rest for --cycles periods, then
settle blocks (``bisolver.settle_limit_cycle``: 5-cycle blocks, slowest mode extrapolated,
settled when the D extremes of two block ends agree to 3e-4), classified on the last block.
Writes a JSON of the points and a plot of the asymmetry against Ca/De with the paper's 0.01
threshold and its line Ca = 3.33 De (+-10 %).

    python benchmarks/asymmetry_near_line.py --points 1:3.52,1:3.64,3:3.62,3:3.70 [--tol 2.5e-5] [--out docs/asymmetry_near_line]
    python benchmarks/asymmetry_near_line.py --plot-only data/runs/asymmetry_near_line.json --out docs/asymmetry_near_line

Rows with "level": 4 in the JSON (squares in the plot) come from level-3 limit-cycle shapes
refined to level 4 and settled there (``benchmarks/limit_cycle_refined.py --settle-blocks``;
the commands are in docs/phase_diagram_nu08.md); rows without a level are level 3.
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

PAPER_LINE = 3.33      # paper: symmetrical for Ca >= 3.33 De at nu = 0.8, lambda = 1
THRESHOLD = 0.01       # paper's rule: symmetrical if | |D_max| - |D_min| | < 0.01


def run_points(points: list[tuple[float, float]], tol: float, cycles: float, blocks: int) -> list[dict]:
    from bisolver.analysis.boundaries import RunConfig, bi_regime

    cfg = RunConfig(level=3, cycles=cycles, tol=tol, settle_blocks=blocks, settle_cycles=5)
    rows = []
    for De, ratio in points:
        t0 = time.perf_counter()
        r = bi_regime(0.8, 1.0, ratio * De, De, cfg, log=lambda m: print(m, flush=True))
        rows.append({"De": De, "Ca/De": ratio, "tol": tol, "regime": r.regime, "asymmetry": r.asymmetry,
                     "D_max": r.D_max, "D_min": r.D_min, "settled": bool(r.converged),
                     "wall_s": round(time.perf_counter() - t0)})
        print(json.dumps(rows[-1]), flush=True)
    return rows


def plot(rows: list[dict], out: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.axvspan(PAPER_LINE, 1.1 * PAPER_LINE, color="0.9", label="paper's line + 10 %")
    ax.axvline(PAPER_LINE, color="0.4", lw=1)
    ax.axhline(THRESHOLD, color="k", ls="--", lw=1, label="threshold 0.01")
    groups = sorted({(r["De"], r["tol"], r.get("level", 3)) for r in rows})
    for De, tol, level in groups:
        sel = sorted((r for r in rows if (r["De"], r["tol"], r.get("level", 3)) == (De, tol, level)),
                     key=lambda r: r["Ca/De"])
        x = [r["Ca/De"] for r in sel]
        y = [r["asymmetry"] for r in sel]
        marker = "o" if level == 3 else "s"
        line, = ax.plot(x, y, "-" if level == 3 else ":", lw=1, label=f"De = {De:g}, tol {tol:g}, level {level}")
        for r in sel:
            ax.plot(r["Ca/De"], r["asymmetry"], marker, color=line.get_color(),
                    mfc=line.get_color() if r["settled"] else "white")
    ax.set_xlabel("Ca / De")
    ax.set_ylabel("| |D_max| - |D_min| | on the last cycle")
    ax.set_title("nu = 0.8, lambda = 1 (hollow: not settled)", fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    png = out.with_suffix(".png")
    fig.savefig(png, dpi=120)
    return png


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", help="comma-separated De:Ca/De pairs")
    ap.add_argument("--tol", type=float, default=2.5e-5)
    ap.add_argument("--cycles", type=float, default=10.0, help="cycles from rest before the settle blocks")
    ap.add_argument("--blocks", type=int, default=5, help="most settle blocks")
    ap.add_argument("--plot-only", help="JSON of earlier points: only plot them")
    ap.add_argument("--out", default="asymmetry_near_line", help="output stem (.json, .png)")
    a = ap.parse_args()
    out = Path(a.out)
    if a.plot_only:
        rows = json.loads(Path(a.plot_only).read_text())
    else:
        if not a.points:
            ap.error("--points or --plot-only is needed")
        pts = [(float(p.split(":")[0]), float(p.split(":")[1])) for p in a.points.split(",")]
        rows = run_points(pts, a.tol, a.cycles, a.blocks)
        out.with_suffix(".json").write_text(json.dumps(rows, indent=1))
    print(f"wrote {plot(rows, out)}")


if __name__ == "__main__":
    main()
