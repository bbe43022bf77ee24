"""Dynamical regimes on the limit cycle (paper, Quasi-spherical phase diagrams section).

Rule on the last cycle: D changes sign and ||D_max| - |D_min|| < 0.01 -> "symmetrical";
changes sign otherwise -> "reorienting"; never changes sign -> "pulsating".
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .cycles import LimitCycleWarning, cycle_samples, limit_cycle

REGIMES = ("symmetrical", "reorienting", "pulsating")


class LimitCycleNotReached(RuntimeError):
    """Raised by ``classify_regime(..., strict=True)`` when the run is too short to tell."""


@dataclass(frozen=True)
class RegimeResult:
    regime: str
    D_max: float
    D_min: float
    asymmetry: float          # ||D_max| - |D_min||
    converged: bool           # limit cycle detected
    cycles: int               # whole cycles in the run
    first_settled: int | None


def regime_of_cycle(D: np.ndarray, threshold: float = 0.01) -> str:
    """The paper's rule applied to the D values of one cycle."""
    D = np.asarray(D, float)
    dmax, dmin = float(D.max()), float(D.min())
    if dmax > 0 > dmin:
        return "symmetrical" if abs(abs(dmax) - abs(dmin)) < threshold else "reorienting"
    return "pulsating"


def analyse_regime(traj: Any, period: float | None = None, threshold: float = 0.01,
                   cycle_tol: float = 5e-3) -> RegimeResult:
    """Regime with the details: extremes of D on the last cycle and limit-cycle status."""
    rep = limit_cycle(traj, period, tol=cycle_tol)
    if rep.n_cycles < 1:
        raise LimitCycleNotReached(f"the run is shorter than one flow period ({rep.period:.4g}); cannot classify")
    # extremes from the raw samples of the last cycle (no interpolation loss)
    t = np.asarray(traj.t, float)
    D = np.asarray(traj.D, float)
    cyc = cycle_samples(t, D, rep.period, n_phase=512)
    last = cyc[-1]
    start = np.ceil(t[0] / rep.period - 1e-9) * rep.period + (rep.n_cycles - 1) * rep.period
    mask = (t >= start - 1e-12) & (t <= start + rep.period + 1e-12)
    vals = np.concatenate([last, D[mask]]) if mask.any() else last
    dmax, dmin = float(vals.max()), float(vals.min())
    return RegimeResult(regime=regime_of_cycle(vals, threshold), D_max=dmax, D_min=dmin,
                        asymmetry=abs(abs(dmax) - abs(dmin)), converged=rep.converged,
                        cycles=rep.n_cycles, first_settled=rep.first_settled)


def classify_regime(traj: Any, period: float | None = None, threshold: float = 0.01,
                    cycle_tol: float = 5e-3, strict: bool = False) -> str:
    """"symmetrical" | "reorienting" | "pulsating" by the paper's rule on the last cycle.

    The limit cycle is detected (cycle-to-cycle change of D below ``cycle_tol``); when it
    is not reached the run is too short to tell: a ``LimitCycleWarning`` is issued (or
    ``LimitCycleNotReached`` raised with ``strict=True``) and the last cycle is classified.
    """
    res = analyse_regime(traj, period, threshold, cycle_tol)
    if not res.converged:
        msg = (f"limit cycle not reached in {res.cycles} cycle(s) (cycle-to-cycle change of D above "
               f"{cycle_tol}); the regime of the last cycle is reported, run longer to be sure")
        if strict:
            raise LimitCycleNotReached(msg)
        warnings.warn(msg, LimitCycleWarning, stacklevel=2)
    return res.regime
