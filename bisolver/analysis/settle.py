"""Reaching the limit cycle of a periodic run sooner: extrapolation of the stroboscopic map.

Sampled at the end of every block of k flow periods, the state of a periodically forced run
follows a map x_{j+1} = Phi(x_j) whose fixed point x* is the limit cycle. Once the faster
modes have decayed, x_j - x* ~ c rho^j v, rho the multiplier (per block) of the slowest
mode; the block differences d_j = x_{j+1} - x_j are then parallel to v and

    rho = d_2 . d_1 / d_1 . d_1,      x* = x_2 + rho / (1 - rho) d_2

(vector Aitken extrapolation, the one-mode case of minimal polynomial extrapolation). The
extrapolation is applied only when it is justified: d_1 and d_2 aligned (cosine >=
``min_alignment``) and 0 < rho < ``max_rho``; otherwise stepping simply goes on.

Why it matters here (measured, docs/phase_diagram_nu08.md): near the reorienting/symmetrical
line the slowest mode of a level-3 vesicle is a tangential drift of the material mesh with a
time constant of ~24 cycles (94 % of the block difference tangential, successive differences
aligned to a cosine of 0.9997), which moves | |D_max| - |D_min| | by ~0.006 over ~100
cycles. One extrapolation lands on the limit cycle: the asymmetry then stays constant to
3e-4 over the next 10 cycles.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np


@dataclass(frozen=True)
class Extrapolation:
    """Result of one extrapolation: the new state (x_2 itself when not applied) and why."""

    state: np.ndarray
    rho: float            # multiplier of the slowest mode per block
    alignment: float      # cosine between the two block differences
    applied: bool
    reason: str


def extrapolate_fixed_point(x0: np.ndarray, x1: np.ndarray, x2: np.ndarray, min_alignment: float = 0.95,
                            max_rho: float = 0.95) -> Extrapolation:
    """One-mode (vector Aitken) extrapolation of three successive states of a contracting map."""
    if not 0.0 < min_alignment <= 1.0:
        raise ValueError(f"min_alignment must be in (0, 1], got {min_alignment}")
    if not 0.0 < max_rho < 1.0:
        raise ValueError(f"max_rho must be in (0, 1), got {max_rho}")
    x0, x1, x2 = (np.asarray(x, dtype=float) for x in (x0, x1, x2))
    if not x0.shape == x1.shape == x2.shape:
        raise ValueError(f"states must have one shape, got {x0.shape}, {x1.shape}, {x2.shape}")
    d1, d2 = (x1 - x0).ravel(), (x2 - x1).ravel()
    n1, n2 = float(np.linalg.norm(d1)), float(np.linalg.norm(d2))
    if n1 == 0.0 or n2 == 0.0:
        return Extrapolation(x2, 0.0, 1.0, False, "already stationary")
    rho = float(d2 @ d1) / (n1 * n1)
    alignment = float(d2 @ d1) / (n1 * n2)
    if alignment < min_alignment:
        return Extrapolation(x2, rho, alignment, False, f"block differences not aligned (cos {alignment:.3f})")
    if not 0.0 < rho < max_rho:
        return Extrapolation(x2, rho, alignment, False, f"multiplier {rho:.3f} outside (0, {max_rho})")
    return Extrapolation(x2 + (rho / (1.0 - rho)) * (x2 - x1), rho, alignment, True, "extrapolated")


def cycle_extremes(t: np.ndarray, D: np.ndarray, period: float) -> np.ndarray:
    """(D_max, D_min) of every whole period [kP, (k+1)P] of the samples, shape (n, 2)."""
    t, D = np.asarray(t, float), np.asarray(D, float)
    n = int(np.floor((t[-1] - t[0]) / period + 1e-6))
    out = []
    for k in range(n):
        m = (t >= t[0] + k * period - 1e-12) & (t <= t[0] + (k + 1) * period + 1e-12)
        out.append((D[m].max(), D[m].min()))
    return np.array(out).reshape(-1, 2)


@dataclass
class SettleReport:
    """Outcome of ``settle``: the final state, the last block's samples and the block log."""

    state: np.ndarray
    last_block: Any                 # what run_block returned for the last block
    settled: bool                   # D extremes of the last two blocks within drift_tol
    cycles: float                   # flow periods simulated in all
    blocks: list[dict] = field(default_factory=list)


def settle(x: np.ndarray, run_block: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray, Any]],
           period: float, block_cycles: int, max_blocks: int = 10, drift_tol: float = 3e-4,
           min_alignment: float = 0.95, max_rho: float = 0.95,
           restore: Callable[[np.ndarray], np.ndarray] | None = None,
           accept: Callable[[np.ndarray, np.ndarray], bool] | None = None,
           log: Callable[[str], None] | None = None) -> SettleReport:
    """Run blocks of ``block_cycles`` periods until the limit cycle, extrapolating the slowest mode.

    run_block(x) -> (x_end, t, D, data): one block from state x (t from the block's start).
    Settled when neither D_max nor D_min of a block's last cycle differs by more than
    ``drift_tol`` from those of the previous block's last cycle. (Block to block, not within a
    block: near the reorienting/symmetrical line the slow mode moves the asymmetry by only
    ~6e-5 per cycle but ~25 times that in all, while a restart costs each block 2-3e-4 over its
    first cycles, measured on a settled cycle; compared block to block the slow drift shows
    4-9e-4, a settled cycle 1e-4.) So at least two blocks are run, and two after an
    extrapolation.
    With three block-end states since the last restart, ``extrapolate_fixed_point`` is tried;
    ``restore`` maps the extrapolated state back onto the constraints (e.g. area and volume)
    and ``accept(x_old, x_new)`` may veto it (e.g. a tangled mesh).
    """
    if block_cycles < 1:
        raise ValueError(f"block_cycles must be >= 1, got {block_cycles}")
    if max_blocks < 2:
        raise ValueError(f"max_blocks must be >= 2 (settling is judged block to block), got {max_blocks}")
    if not drift_tol > 0:
        raise ValueError(f"drift_tol must be > 0, got {drift_tol}")
    states = [np.asarray(x, dtype=float)]
    blocks: list[dict] = []
    cycles, settled, data, last_ext = 0.0, False, None, None
    for b in range(max_blocks):
        t0 = time.perf_counter()
        x_end, t, D, data = run_block(states[-1])
        cycles += block_cycles
        ext = cycle_extremes(t, D, period)
        if not len(ext):
            raise ValueError(f"run_block returned less than one period ({period:g}) of samples")
        drift = float(np.abs(ext[-1] - last_ext).max()) if last_ext is not None else float("inf")
        last_ext = ext[-1]
        entry = {"block": b, "cycles": cycles, "D_max": float(ext[-1, 0]), "D_min": float(ext[-1, 1]),
                 "asymmetry": float(abs(abs(ext[-1, 0]) - abs(ext[-1, 1]))), "drift": drift,
                 "extrapolated": False, "wall_s": time.perf_counter() - t0}
        blocks.append(entry)
        states.append(np.asarray(x_end, dtype=float))
        if drift < drift_tol:
            settled = True
        elif len(states) >= 3 and b < max_blocks - 1:
            ex = extrapolate_fixed_point(states[-3], states[-2], states[-1], min_alignment, max_rho)
            entry.update(rho=ex.rho, alignment=ex.alignment, reason=ex.reason)
            new = ex.state
            if ex.applied and restore is not None:
                new = restore(new)
            if ex.applied and (accept is None or accept(states[-1], new)):
                entry["extrapolated"] = True
                states = [new]          # the map's history restarts at the extrapolated state
            elif ex.applied:
                entry["reason"] = "extrapolated state rejected"
        if log:
            log(f"block {b}: {cycles:g} cycles, asymmetry {entry['asymmetry']:.4f}, drift {drift:.2g}"
                + (f", rho {entry['rho']:.3f}, {entry['reason']}" if "rho" in entry else ""))
        if settled:
            break
    return SettleReport(states[-1], data, settled, cycles, blocks)


def settle_limit_cycle(vesicle: Any, flow: Any, lam: float = 1.0, block_cycles: int = 5, max_blocks: int = 10,
                       drift_tol: float = 3e-4, tol: float | None = None, settings: Any = None,
                       log: Callable[[str], None] | None = None,
                       on_block: Callable[[int, Any], None] | None = None) -> SettleReport:
    """``settle`` for a vesicle in a periodic flow (``flow.period``): blocks are
    ``bisolver.simulate`` runs; extrapolated shapes are projected back onto the vesicle's
    area and volume and refused if a triangle flips. ``report.last_block`` is the last
    block's ``Trajectory`` (classify the regime on it); ``report.state`` its final vertices.
    ``on_block(k, trajectory)`` is called after every block (e.g. to save its final shape, so
    that a long run killed midway loses at most one block).
    """
    import bisolver
    from ..surface.geometry import enclosed_volume, face_vectors, total_area
    from ..surface.geometry import project_area_volume

    period = float(getattr(flow, "period", 0.0) or 0.0)
    if not period > 0:
        raise ValueError("settle_limit_cycle needs a periodic flow (with a period > 0, e.g. LAOE)")
    faces = np.asarray(vesicle.faces)
    area0, volume0 = total_area(vesicle.vertices, faces), enclosed_volume(vesicle.vertices, faces)
    blocks_run = 0

    def run_block(x: np.ndarray):
        nonlocal blocks_run
        traj = bisolver.simulate(bisolver.Vesicle(x, faces), flow, lam=lam, t_end=block_cycles * period,
                                 tol=tol, settings=settings)
        if on_block is not None:
            on_block(blocks_run, traj)
        blocks_run += 1
        return traj.final_vertices, np.asarray(traj.t), np.asarray(traj.D), traj

    def accept(x_old: np.ndarray, x_new: np.ndarray) -> bool:
        return bool(np.all(np.isfinite(x_new))
                    and np.all(np.einsum("ij,ij->i", face_vectors(x_old, faces), face_vectors(x_new, faces)) > 0))

    return settle(np.asarray(vesicle.vertices, float), run_block, period, block_cycles, max_blocks, drift_tol,
                  restore=lambda x: project_area_volume(x, faces, area0, volume0), accept=accept, log=log)
