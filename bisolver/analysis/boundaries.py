"""Phase boundaries of the LAOE regimes located by bisection in Ca at fixed De (BI solver).

The regimes are ordered in Ca at fixed De: pulsating (small Ca/De), reorienting, symmetrical
(large Ca/De). Boundary 1 (pulsating/reorienting, paper Eq. CaDe1) and boundary 2
(reorienting/symmetrical, Eq. CaDe2) are each bracketed by two Ca values of different
regime and the bracket halved (geometrically) until its ratio is below ``rel_tol``. Every
evaluation is one ``bisolver.simulate`` run classified with ``analyse_regime`` on its last
cycle; solver units (Ca, De non-dimensional, time by mu_out a^3 / kappa).
A run that cannot continue (``SimulationError``: unresolved mesh; GMRES breakdown) is
recorded as a "failed" evaluation and the bisection tries the points a third of the way
either side of the failed midpoint instead; if those fail too, that boundary keeps its
current bracket and ``BoundaryResult.failed`` names the failed Ca values.
"""
from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace
from typing import Any, Callable

import numpy as np

from .regimes import RegimeResult, analyse_regime

_ORDER = {"pulsating": 0, "reorienting": 1, "symmetrical": 2}


@dataclass(frozen=True)
class RunConfig:
    """Numerics of one boundary evaluation: mesh level, cycles simulated, step tolerance.

    settle_blocks > 0: after ``cycles`` from rest, up to that many further blocks of
    ``settle_cycles`` periods with the slowest mode extrapolated away (``settle``); the
    regime is then read on the last block, and ``converged`` says whether it had settled.
    """

    level: int = 2
    cycles: float = 3.0
    tol: float = 1e-2
    shape: str = "prolate"
    settle_blocks: int = 0
    settle_cycles: int = 5

    def __post_init__(self) -> None:
        if int(self.settle_blocks) < 0:
            raise ValueError(f"settle_blocks must be >= 0, got {self.settle_blocks}")
        if self.settle_blocks and int(self.settle_blocks) < 2:
            raise ValueError(f"settle_blocks must be 0 or >= 2 (settling is judged block to block), got {self.settle_blocks}")
        if self.settle_blocks and int(self.settle_cycles) < 1:
            raise ValueError(f"settle_cycles must be >= 1, got {self.settle_cycles}")


@dataclass
class BoundaryResult:
    """Brackets [Ca_lo, Ca_hi] of both boundaries at one De, with every evaluation made."""

    nu: float
    lam: float
    De: float
    pulsating_reorienting: tuple[float, float] | None
    reorienting_symmetrical: tuple[float, float] | None
    evaluations: list[dict[str, Any]] = field(default_factory=list)

    @staticmethod
    def _mid(b: tuple[float, float] | None) -> float:
        return float(np.sqrt(b[0] * b[1])) if b else float("nan")

    @property
    def slope1(self) -> float:
        """Ca/De at the pulsating/reorienting boundary (geometric bracket midpoint)."""
        return self._mid(self.pulsating_reorienting) / self.De

    @property
    def slope2(self) -> float:
        """Ca/De at the reorienting/symmetrical boundary."""
        return self._mid(self.reorienting_symmetrical) / self.De

    @property
    def failed(self) -> list[float]:
        """Ca of the evaluations that stopped with an error (their regime is unknown)."""
        return [e["Ca"] for e in self.evaluations if e["regime"] == "failed"]

    @property
    def D0(self) -> float:
        """Largest D_max over the evaluations (the paper's D_o for Eqs. CaDe1/CaDe2)."""
        vals = [e["D_max"] for e in self.evaluations if np.isfinite(e.get("D_max", np.nan))]
        return float(max(vals)) if vals else float("nan")


def bi_regime(nu: float, lam: float, Ca: float, De: float, cfg: RunConfig = RunConfig(),
              log: Callable[[str], None] | None = None) -> RegimeResult:
    """Regime of one BI run (relaxed ``cfg.shape`` vesicle, ``cfg.cycles`` flow periods, then
    ``cfg.settle_blocks`` settle blocks if set; ``log`` receives their progress)."""
    import bisolver

    v = bisolver.make_vesicle(nu=nu, level=cfg.level, shape=cfg.shape, relax=True)
    flow = bisolver.LAOE(Ca=Ca, De=De)
    traj = bisolver.simulate(v, flow, lam=lam, t_end=cfg.cycles / De, tol=cfg.tol)
    settled = None
    if cfg.settle_blocks > 0:
        from .settle import settle_limit_cycle

        rep = settle_limit_cycle(bisolver.Vesicle(traj.final_vertices, v.faces), flow, lam, cfg.settle_cycles,
                                 cfg.settle_blocks, tol=cfg.tol,
                                 log=(lambda m: log(f"De={De:g} Ca={Ca:.4g}: {m}")) if log else None)
        traj, settled = rep.last_block, rep.settled
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = analyse_regime(traj)
    return res if settled is None else replace(res, converged=res.converged and settled)


def locate_boundaries(nu: float, lam: float, De: float, ca_lo: float, ca_hi: float, rel_tol: float = 0.1,
                      cfg: RunConfig = RunConfig(), evaluate: Callable[[float], RegimeResult] | None = None,
                      log: Callable[[str], None] | None = None) -> BoundaryResult:
    """Bisect in Ca on [ca_lo, ca_hi] at fixed De for both regime boundaries.

    ``ca_lo`` should pulsate and ``ca_hi`` be symmetrical; if not, the boundary that the
    interval does not bracket is returned as None. ``evaluate(Ca)`` replaces the BI run (for
    tests or the quasi-spherical model). rel_tol: stop when Ca_hi / Ca_lo - 1 < rel_tol.
    """
    if not 0 < ca_lo < ca_hi:
        raise ValueError(f"need 0 < ca_lo < ca_hi, got ca_lo = {ca_lo}, ca_hi = {ca_hi}")
    if not rel_tol > 0:
        raise ValueError(f"rel_tol must be > 0, got {rel_tol}")
    if not De > 0:
        raise ValueError(f"De must be > 0, got {De}")
    ev = evaluate or (lambda Ca: bi_regime(nu, lam, Ca, De, cfg, log))
    cache: dict[float, RegimeResult] = {}
    evals: list[dict[str, Any]] = []

    def regime(Ca: float) -> int | None:
        """0, 1, 2 by _ORDER; None if the run stopped with an error."""
        # the same point reached by another route differs in the last bits (15^(1/3) * 15
        # vs 15^(2/3)): match it instead of running it again
        Ca = next((c for c in cache if abs(c - Ca) <= 1e-9 * Ca), Ca)
        if Ca not in cache:
            t0 = time.perf_counter()
            try:
                r = ev(Ca)
            except RuntimeError as exc:   # SimulationError, GMRES breakdown: the point is unknown
                cache[Ca] = None
                evals.append({"Ca": Ca, "De": De, "regime": "failed", "D_max": np.nan, "D_min": np.nan,
                              "asymmetry": np.nan, "converged": False, "wall_s": time.perf_counter() - t0,
                              "error": f"{type(exc).__name__}: {exc}"[:300]})
                if log:
                    log(f"De={De:g} Ca={Ca:.4g}: failed ({evals[-1]['error']})")
                return None
            cache[Ca] = r
            evals.append({"Ca": Ca, "De": De, "regime": r.regime, "D_max": r.D_max, "D_min": r.D_min,
                          "asymmetry": r.asymmetry, "converged": r.converged, "wall_s": time.perf_counter() - t0})
            if log:
                log(f"De={De:g} Ca={Ca:.4g}: {r.regime} (D {r.D_min:+.3f}..{r.D_max:+.3f}, "
                    f"converged={r.converged}, {evals[-1]['wall_s']:.0f} s)")
        r = cache[Ca]
        return None if r is None else _ORDER[r.regime]

    def split(lo: float, hi: float) -> tuple[float, int] | None:
        """A classified point inside (lo, hi): the geometric midpoint, else the points a third
        of the way from either end; None if all three runs failed."""
        for a in (0.5, 2.0 / 3.0, 1.0 / 3.0):
            mid = float(lo ** (1.0 - a) * hi ** a)
            rm = regime(mid)
            if rm is not None:
                return mid, rm
        return None

    def bisect(lo: float, hi: float, level: int) -> tuple[float, float]:
        """Shrink [lo, hi] with regime(lo) < level <= regime(hi)."""
        while hi / lo - 1 > rel_tol:
            got = split(lo, hi)
            if got is None:
                break
            mid, rm = got
            if rm >= level:
                hi = mid
            else:
                lo = mid
        return lo, hi

    r_lo, r_hi = regime(ca_lo), regime(ca_hi)
    b1 = b2 = None
    if r_lo is None or r_hi is None:   # an end of the interval failed: nothing is bracketed
        return BoundaryResult(nu, lam, De, None, None, evals)
    if r_lo < 1 <= r_hi:
        # one midpoint may already separate both boundaries
        lo, hi = ca_lo, ca_hi
        while hi / lo - 1 > rel_tol:
            got = split(lo, hi)
            if got is None:
                b1 = (lo, hi)
                b2 = (lo, hi) if r_hi == 2 else None
                break
            mid, rm = got
            if rm == 1:
                b1 = bisect(lo, mid, 1)
                if r_hi == 2:
                    b2 = bisect(mid, hi, 2)
                break
            if rm == 0:
                lo = mid
            else:
                hi = mid
        else:
            b1 = (lo, hi)
        if b1 is None:  # no reorienting point found: both boundaries inside the final bracket
            b1 = (lo, hi)
            b2 = (lo, hi) if r_hi == 2 else None
    elif r_lo == 1 and r_hi == 2:
        b2 = bisect(ca_lo, ca_hi, 2)
    return BoundaryResult(nu, lam, De, b1, b2, evals)
