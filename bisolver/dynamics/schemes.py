"""Time integration schemes of the vesicle shape; the one step loop that uses them is ``step_loop``.

A scheme says, for a step of size dt from X^n (state ``s``): where to solve for the velocity
(shape, time, implicit bending step, known extra traction), the local error estimate, the
displacement, and its step-size rule.

* Euler (``explicit`` and ``semi-implicit``): the velocity at X^n and t_n;
  X^{n+1} = X^n + dt u (``mesh_motion="material"``) or X^n + dt (u . n) n ("normal").
  Explicit bending is stable only for dt below ~ h^3 / kappa; semi-implicit bending,
  f_b(X^n) + alpha dt B u (B the linearised leading bending operator, ``bie.membrane_solver``;
  Veerapaneni et al. 2009), is stable far beyond, so dt is set by accuracy.
  Error: err = dt^2 / 2 max|u_n^n - u_n^{n-1}| / dt_{n-1} (no extra solve); the next dt is
  dt 0.9 (tol/err)^(1/2) within [0.2, 2].
* SBDF2 (second order, variable step; Veerapaneni et al. 2009): the operators, the flow and
  the explicit bending at the extrapolated shape X_e = X^n + w (X^n - X^{n-1}), w = dt/dt_prev,
  the bending linearised about X_e:
      a0 X^{n+1} - (1 + w) X^n + a2 X^{n-1} = dt u^{n+1},  a0 = (1 + 2w)/(1 + w),  a2 = w^2/(1 + w),
      [[f]] = f_b(X_e) + alpha B (X^{n+1} - X_e) + T sigma,
  i.e. the semi-implicit solve with dt_implicit = dt/a0 and the known part of
  B (X^{n+1} - X_e) added to f_b. Error: (1+w)^2/(6 w (1+2w)) dt^3 |u_tt| (2/9 dt^3 |u_tt| at
  w = 1), u_tt the second divided difference of the last three normal velocities; the next dt
  is dt 0.93 (tol/err)^(0.3/3) (err_prev/err)^(0.4/3) within [0.2, 1.5] (a PI controller,
  Gustafsson 1991; err_prev the last accepted step's estimate; a rejected step is retried
  with dt 0.93 (tol/err)^(1/3)). A step that would end just short of t_stop is
  split in two equal ones, so that w stays <= 2 < 1 + sqrt 2, where variable-step BDF2 is
  zero-stable. Its first step (no history) is semi-implicit Euler.
"""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from .settings import SolverSettings

if TYPE_CHECKING:   # (the step loop's types; imported for annotations only)
    from ..bie.velocity import Evaluation, ShapeSystem
    from .stepper import StepperState

MIN_STEP_FACTOR = 0.2           # dt_new / dt never below this after a step
GROWTH_WITHOUT_ESTIMATE = 1.25  # dt_new / dt while a scheme has no error estimate yet (first steps)
EULER_SAFETY = 0.9
EULER_MAX_GROWTH = 2.0
BDF2_SAFETY = 0.93       # with the PI gains: steady error 0.93^(3/0.3) = 0.48 tol, as the I controller's 0.8^3
BDF2_MAX_GROWTH = 1.5
BDF2_MAX_RATIO = 2.0     # w = dt / dt_prev at most this (zero stability needs w < 1 + sqrt 2)
PI_K_I, PI_K_P = 0.3, 0.4   # sbdf2's PI gains (x 1/k): the I controller's dt swung 14x in cycles of ~12 steps at
                            # the stability limit (Ca 300), rejecting 29 % of the solves (docs/solver.md)


def step_factor(tol: float, err: float, order: int, safety: float, max_growth: float) -> float:
    """dt_new / dt for a local error err ~ dt^(order + 1): safety (tol/err)^(1/(order+1)),
    within [MIN_STEP_FACTOR, max_growth]."""
    return min(max_growth, max(MIN_STEP_FACTOR, safety * (tol / max(err, 1e-300)) ** (1.0 / (order + 1))))


def pi_step_factor(tol: float, err: float, err_prev: float, order: int, safety: float, max_growth: float) -> float:
    """dt_new / dt of the PI controller (Gustafsson 1991; k = order + 1):
    safety (tol/err)^(PI_K_I/k) (err_prev/err)^(PI_K_P/k), within [MIN_STEP_FACTOR, max_growth];
    err_prev <= 0 (no previous estimate): the I controller ``step_factor``."""
    if err_prev <= 0:
        return step_factor(tol, err, order, safety, max_growth)
    k, e = order + 1.0, max(err, 1e-300)
    f = safety * (tol / e) ** (PI_K_I / k) * (err_prev / e) ** (PI_K_P / k)
    return min(max_growth, max(MIN_STEP_FACTOR, f))


def bdf2_error_constant(omega: float) -> float:
    """C(w) of the local error C dt^3 |d3X/dt3| of variable-step BDF2 (2/9 at w = 1)."""
    return (1.0 + omega) ** 2 / (6.0 * omega * (1.0 + 2.0 * omega))


class Euler:
    """Explicit (``semi=False``) or semi-implicit Euler; ``keeps_history``: the run is sbdf2 and
    this is its first step, so the new state carries the history sbdf2 needs."""

    order, safety, max_growth = 1, EULER_SAFETY, EULER_MAX_GROWTH
    evaluates_at_end = False      # the velocity belongs to the start of the step
    judges_retried_steps = False  # a step retried shorter (tangled mesh) keeps the longer one's error

    def __init__(self, settings: SolverSettings, semi: bool, keeps_history: bool) -> None:
        self.settings, self.semi, self.keeps_history = settings, semi, keeps_history

    def propose(self, s: "StepperState", remaining: float) -> tuple[float, bool, bool]:
        """(dt, last: it reaches t_stop, shortened: cut to land on t_stop)."""
        dt = min(s.dt, remaining)
        return dt, dt >= remaining, remaining < s.dt

    def shape_at(self, s: "StepperState", dt: float) -> np.ndarray:
        return s.vertices

    def time_at(self, s: "StepperState", dt: float) -> float:
        return s.t

    def implicit_dt(self, s: "StepperState", dt: float) -> float:
        return self.settings.alpha() * dt if self.semi else 0.0

    def extra_traction(self, system: "ShapeSystem", s: "StepperState", dt: float) -> np.ndarray | None:
        return None

    def error(self, s: "StepperState", un: np.ndarray, dt: float) -> float | None:
        """dt^2 / 2 max|du_n/dt| from the last two normal velocities (None: no history)."""
        if s.un_prev is None:
            return None
        return 0.5 * dt * dt * np.abs(un - s.un_prev).max() / s.dt_prev

    def next_dt(self, s: "StepperState", dt: float, err: float | None, cut_to_stop: bool) -> float:
        """The proposal for the step after this one (err None: no estimate yet)."""
        st = self.settings
        if err is None:
            return s.dt if not st.adaptive else min(st.dt_max, s.dt * GROWTH_WITHOUT_ESTIMATE)
        new_dt = min(st.dt_max, max(st.dt_min, dt * step_factor(st.tol, err, self.order, self.safety,
                                                                 self.max_growth)))
        return max(new_dt, s.dt) if cut_to_stop else new_dt   # a step cut to hit t_stop does not limit the next

    def displacement(self, s: "StepperState", ev: "Evaluation", un: np.ndarray, dt: float) -> np.ndarray:
        if self.settings.mesh_motion == "material":
            return dt * ev.sol.u
        return dt * un[:, None] * ev.ops.normals


class SBDF2:
    """Variable-step second-order semi-implicit BDF (module docstring)."""

    order, safety, max_growth = 2, BDF2_SAFETY, BDF2_MAX_GROWTH
    evaluates_at_end = True      # the velocity belongs to the end of the step
    judges_retried_steps = True  # a retried step has another extrapolated shape: judged anew
    keeps_history = True

    def __init__(self, settings: SolverSettings) -> None:
        self.settings = settings

    @staticmethod
    def _weights(s: "StepperState", dt: float) -> tuple[float, float, float]:
        """(w, a0, a2) of the step dt after dt_prev."""
        w = dt / s.dt_prev
        return w, (1.0 + 2.0 * w) / (1.0 + w), w * w / (1.0 + w)

    def propose(self, s: "StepperState", remaining: float) -> tuple[float, bool, bool]:
        """All of what remains if it fits, half of it if it fits in two (no sliver of a last
        step), else the proposal (at most BDF2_MAX_RATIO dt_prev). Returns (dt, last, shortened)."""
        proposal = min(s.dt, BDF2_MAX_RATIO * s.dt_prev)
        if proposal >= remaining:
            dt, last = remaining, True
        elif remaining < 2.0 * proposal:
            dt, last = 0.5 * remaining, False
        else:
            dt, last = proposal, False
        return dt, last, dt < proposal

    def shape_at(self, s: "StepperState", dt: float) -> np.ndarray:
        w, _, _ = self._weights(s, dt)
        return s.vertices + w * (s.vertices - s.vertices_prev)

    def time_at(self, s: "StepperState", dt: float) -> float:
        return s.t + dt

    def implicit_dt(self, s: "StepperState", dt: float) -> float:
        _, a0, _ = self._weights(s, dt)
        return self.settings.alpha() * dt / a0

    def extra_traction(self, system: "ShapeSystem", s: "StepperState", dt: float) -> np.ndarray:
        """alpha c_e B dX, the known part of alpha B (X^{n+1} - X_e) = alpha ((dt/a0) B u + c_e B dX),
        c_e = a2/a0 - w = -w (1 + w)/(1 + 2 w), dX = X^n - X^{n-1}."""
        w, _, _ = self._weights(s, dt)
        c_e = -w * (1.0 + w) / (1.0 + 2.0 * w)
        ops, dX = system.ops, s.vertices - s.vertices_prev
        return (self.settings.alpha() * c_e) * (ops.Nm @ (ops.V @ dX.reshape(-1))).reshape(-1, 3)

    def error(self, s: "StepperState", un: np.ndarray, dt: float) -> float | None:
        """C(w) dt^3 |u_tt| over (t_{n-1}, t_n, t_{n+1}) (None: fewer than three velocities)."""
        if s.un_prev2 is None or s.dt_prev2 <= 0:
            return None
        w, _, _ = self._weights(s, dt)
        utt = 2.0 * ((un - s.un_prev) / dt - (s.un_prev - s.un_prev2) / s.dt_prev) / (dt + s.dt_prev)
        return bdf2_error_constant(w) * dt ** 3 * np.abs(utt).max()

    def next_dt(self, s: "StepperState", dt: float, err: float | None, cut_to_stop: bool) -> float:
        st = self.settings
        if err is None:
            new_dt = s.dt if not st.adaptive else min(st.dt_max, dt * GROWTH_WITHOUT_ESTIMATE)
        else:
            new_dt = min(st.dt_max, max(st.dt_min, dt * pi_step_factor(st.tol, err, s.err_prev, self.order,
                                                                        self.safety, self.max_growth)))
        if cut_to_stop:   # cut to hit t_stop: keep the proposal, within w <= BDF2_MAX_RATIO of this step
            new_dt = min(max(new_dt, s.dt), BDF2_MAX_RATIO * dt)
        return new_dt

    def displacement(self, s: "StepperState", ev: "Evaluation", un: np.ndarray, dt: float) -> np.ndarray:
        """(dt u + a2 dX) / a0: X^{n+1} - X^n from the BDF2 relation."""
        _, a0, a2 = self._weights(s, dt)
        vel = ev.sol.u if self.settings.mesh_motion == "material" else un[:, None] * ev.ops.normals
        return (dt * vel + a2 * (s.vertices - s.vertices_prev)) / a0


def scheme_for(settings: SolverSettings, s: "StepperState") -> Any:
    """The scheme of the next step: sbdf2 once it has a history, else (semi-implicit) Euler."""
    if settings.scheme == "sbdf2" and s.vertices_prev is not None and s.dt_prev > 0:
        return SBDF2(settings)
    return Euler(settings, semi=settings.scheme in ("semi-implicit", "sbdf2"), keeps_history=settings.scheme == "sbdf2")
