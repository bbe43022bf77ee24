"""Breakup of a clean drop in steady planar extension: classify one run, bisect for Ca_c.

A drop starts spherical in grad_u = Ca diag(1, -1, 0) (drop units, docs/droplets.md) and is
stepped by ``dynamics.droplet_run.DropletStepper``. With tau = (2 lam + 3)(19 lam + 16) /
(40 (lam + 1)) the l = 2 relaxation time and D = (L - B)/(L + B) from the surface extents
L = lx, B = ly, a run ends as

* ``steady``: at t >= ``t_min_tau`` tau (or at ``t_max_tau`` if that is not later), D changed
  by less than ``steady_tol`` over the last ``window_tau`` tau;
* ``breaking``: L/B reached ``lb_break`` (D = (lb - 1)/(lb + 1)), or the run stopped with a
  SimulationError (the mesh outgrew its fixed connectivity) after D had passed ``d_grow``;
* ``undecided``: neither by ``t_max_tau`` tau, or a SimulationError below ``d_grow``.

``bisect_critical_ca`` halves a bracket [lo, hi] (lo steady, hi breaking) until it is narrower
than ``width``; an undecided run stops the bisection. Used by benchmarks/droplet_breakup.py and
tests/test_droplet_breakup.py.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..dynamics.droplet_run import DropletSettings, DropletStepper
from ..dynamics.flows import PlanarExtension
from ..dynamics.stepper import as_grad_fn
from ..errors import SimulationError
from ..surface.droplet import make_droplet
from ..surface.extents import surface_lengths


def relaxation_time(lam: float) -> float:
    """The l = 2 shape relaxation time of a drop, in mu_out a / gamma."""
    return (2 * lam + 3) * (19 * lam + 16) / (40 * (lam + 1))


@dataclass(frozen=True)
class BreakupCriteria:
    """When a run counts as steady or breaking (times in relaxation times tau)."""

    t_min_tau: float = 30.0
    t_max_tau: float = 100.0
    window_tau: float = 5.0
    steady_tol: float = 5e-4
    lb_break: float = 3.0
    d_grow: float = 0.4


@dataclass
class BreakupRun:
    """One run: its outcome and why, the end state, and its cost."""

    Ca: float
    lam: float
    level: int
    outcome: str                 # "steady", "breaking" or "undecided"
    reason: str
    t_end: float                 # time the run ended (mu_out a / gamma)
    D_end: float
    D_max: float
    drift: float                 # D change over the last window (steady test), NaN if too short
    steps: int
    cpu_s: float
    t: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))
    D: np.ndarray = field(repr=False, default_factory=lambda: np.zeros(0))

    @property
    def tau(self) -> float:
        return relaxation_time(self.lam)

    @property
    def lb_end(self) -> float:
        return (1 + self.D_end) / (1 - self.D_end)

    def time_to(self, lb: float) -> float:
        """The first time (in tau) at which L/B reached ``lb``, linearly interpolated between
        steps; NaN if it never did. Beyond Ca_c every L/B is reached, and the times to two
        thresholds differ by the fast stretch after the saddle-node's bottleneck."""
        d = (lb - 1) / (lb + 1)
        k = int(np.argmax(self.D >= d)) if self.D.size and self.D.max() >= d else -1
        if k <= 0:
            return float("nan") if k < 0 else float(self.t[0]) / self.tau
        t = self.t[k - 1] + (d - self.D[k - 1]) / (self.D[k] - self.D[k - 1]) * (self.t[k] - self.t[k - 1])
        return float(t) / self.tau


def classify_run(Ca: float, lam: float = 1.0, level: int = 3, criteria: BreakupCriteria | None = None,
                 settings: DropletSettings | None = None, drop: Any = None) -> BreakupRun:
    """Run a spherical drop (or ``drop``) at Ca, lam until it is steady, breaking or out of time."""
    c = criteria or BreakupCriteria()
    tau = relaxation_time(lam)
    stepper = DropletStepper(drop if drop is not None else make_droplet(level), lam, settings)
    grad_fn = as_grad_fn(PlanarExtension(Ca=Ca))
    d_break = (c.lb_break - 1) / (c.lb_break + 1)
    ts, Ds = [0.0], [0.0]
    t_max, window = c.t_max_tau * tau, c.window_tau * tau
    outcome, reason, drift = "undecided", f"neither by t = {c.t_max_tau:g} tau", float("nan")
    cpu0, steps = time.process_time(), 0
    while stepper.t < t_max - 1e-12:
        try:
            stepper.step(grad_fn, t_max)
        except SimulationError as err:
            D_max = max(Ds)
            if D_max >= c.d_grow:
                outcome, reason = "breaking", (f"mesh failed at t = {stepper.t / tau:.1f} tau after L/B "
                                               f"{(1 + D_max) / (1 - D_max):.2f}")
            else:
                reason = f"SimulationError below D {c.d_grow:g}: {err.reason}"
            break
        steps += 1
        lx, ly, _ = surface_lengths(stepper.vertices, stepper.faces)
        ts.append(stepper.t)
        Ds.append((lx - ly) / (lx + ly))
        if Ds[-1] >= d_break:
            outcome, reason = "breaking", f"L/B {c.lb_break:g} at t = {stepper.t / tau:.1f} tau"
            break
        if stepper.t >= window:
            drift = Ds[-1] - float(np.interp(stepper.t - window, ts, Ds))
            if stepper.t >= c.t_min_tau * tau and abs(drift) < c.steady_tol:
                outcome, reason = "steady", f"dD < {c.steady_tol:g} over {c.window_tau:g} tau at t = {stepper.t / tau:.1f} tau"
                break
    if outcome == "undecided" and stepper.t >= t_max - 1e-12 and abs(drift) < c.steady_tol:
        outcome, reason = "steady", f"dD < {c.steady_tol:g} over {c.window_tau:g} tau at t = {stepper.t / tau:.1f} tau"
    return BreakupRun(float(Ca), float(lam), int(level), outcome, reason, stepper.t, Ds[-1], max(Ds), drift, steps,
                      time.process_time() - cpu0, np.array(ts), np.array(Ds))


def bisect_critical_ca(lam: float, lo: float, hi: float, width: float, level: int = 3,
                       criteria: BreakupCriteria | None = None, settings: DropletSettings | None = None,
                       on_run: Callable[[BreakupRun], None] | None = None) -> tuple[float, float, list[BreakupRun]]:
    """Bracket Ca_c: returns (lo, hi, runs) with lo the largest steady Ca and hi the smallest
    breaking one found. The end points are run first; lo must be steady and hi breaking
    (ValueError otherwise). An undecided run ends the bisection with the bracket so far."""
    runs: list[BreakupRun] = []

    def run(Ca: float) -> BreakupRun:
        r = classify_run(Ca, lam, level, criteria, settings)
        runs.append(r)
        if on_run is not None:
            on_run(r)
        return r

    for Ca, want in ((lo, "steady"), (hi, "breaking")):
        r = run(Ca)
        if r.outcome != want:
            raise ValueError(f"Ca = {Ca:g} (lam {lam:g}, level {level}) is {r.outcome} ({r.reason}), not {want}")
    while hi - lo > width:
        mid = 0.5 * (lo + hi)
        r = run(mid)
        if r.outcome == "steady":
            lo = mid
        elif r.outcome == "breaking":
            hi = mid
        else:
            break
    return lo, hi, runs


@dataclass(frozen=True)
class SaddleNodeFit:
    """t_break = A (Ca - Ca_c)^(-1/2) + t0, the passage time past a saddle-node (times in tau)."""

    Ca_c: float
    A: float
    t0: float
    rms: float        # rms residual of the fitted times (tau)

    def apparent_critical_ca(self, window_tau: float) -> float:
        """The Ca below which a drop watched for ``window_tau`` (> t0) does not break in time:
        Ca_c + (A / (window_tau - t0))^2."""
        if not window_tau > self.t0:
            raise ValueError(f"window_tau must exceed t0 = {self.t0:.3g}, got {window_tau}")
        return self.Ca_c + (self.A / (window_tau - self.t0)) ** 2


def saddle_node_fit(ca: Any, t_break_tau: Any) -> SaddleNodeFit:
    """Ca_c, A and t0 of t_break = A (Ca - Ca_c)^(-1/2) + t0 through the times (in tau) at which
    drops above Ca_c break (critical slowing down near a saddle-node bifurcation): least squares
    in (A, t0) for each Ca_c, and Ca_c below the smallest Ca by a bounded scalar search; three
    runs give an exact fit."""
    from scipy.optimize import minimize_scalar

    ca, t = np.asarray(ca, dtype=float), np.asarray(t_break_tau, dtype=float)
    if ca.shape != t.shape or ca.size < 3:
        raise ValueError(f"need at least three (Ca, t_break) pairs of equal length, got {ca.size} and {t.size}")
    if not (np.all(np.isfinite(ca)) and np.all(np.isfinite(t)) and np.all(t > 0)):
        raise ValueError("Ca and t_break must be finite and t_break > 0")

    def solve(cc: float) -> tuple[float, np.ndarray]:
        X = np.column_stack([(ca - cc) ** -0.5, np.ones_like(ca)])
        coef = np.linalg.lstsq(X, t, rcond=None)[0]
        return float(np.sum((X @ coef - t) ** 2)), coef

    top = ca.min()
    res = minimize_scalar(lambda cc: solve(cc)[0], bounds=(top - 10 * (ca.max() - top + 1e-12), top * (1 - 1e-9)),
                          method="bounded", options={"xatol": 1e-10})
    rss, (A, t0) = solve(float(res.x))
    return SaddleNodeFit(float(res.x), float(A), float(t0), float(np.sqrt(rss / ca.size)))
