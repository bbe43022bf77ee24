"""Time stepping of the vesicle shape: explicit and semi-implicit Euler, adaptive dt,
area/volume projection and tangential mesh relaxation.

One step from X^n (shape at t_n) with the flow gradient E(t_n):
* explicit:      solve  L u + S[[f]] = u_inf,  div_s u = 0  with f_b = f_b(X^n)  (stable
  only for dt below ~ h^3 / kappa: the bending modes are stiff);
* semi-implicit: the same with f_b(X^n) + dt B u, B the linearised leading bending operator
  (``membrane``), i.e. bending at the new level (Veerapaneni et al. 2009): stable far beyond
  the explicit limit, so dt is set by accuracy.
* sbdf2 (second order, variable step): BDF2 with the operators, the flow and the explicit
  bending evaluated at the extrapolated shape X_e = X^n + w (X^n - X^{n-1}), w = dt/dt_prev,
  and the bending linearised about X_e (Veerapaneni et al. 2009's SBDF2):
      a0 X^{n+1} - (1 + w) X^n + a2 X^{n-1} = dt u^{n+1},
      a0 = (1 + 2w)/(1 + w), a2 = w^2/(1 + w),
      [[f]] = f_b(X_e) + B (X^{n+1} - X_e) + T sigma,
  so that the solve is the semi-implicit one with dt_implicit = dt/a0 and the known part of
  B (X^{n+1} - X_e) added to f_b. The first step (no history) is semi-implicit Euler.
Then X^{n+1} = X^n + dt u (``mesh_motion="material"``, default) or X^n + dt (u . n) n
("normal"), followed by a tangential mesh relaxation (umbrella operator projected on the
tangent plane, a fraction ``relax_rate * dt * (1 + |E|)`` per step, capped at 1/2) and a
projection onto the initial area and volume (Newton on the two constraints along their
gradients; it removes the O(dt^2) per-step error the linear constraint leaves).

Factorisations: the LU of the reduced (tension, bending) system is rebuilt every
``refactor_every`` steps; in between, the previous one preconditions GMRES on the current
system (a few iterations; the step refactorises if GMRES does not converge in 20, the next one
if it needed more than 12). Rebuilding at step counts that divide ``checkpoint_every`` keeps a
resumed run identical to the original.

Adaptive dt (sbdf2): the local error of variable-step BDF2 is (1+w)^2/(6 w (1+2w)) dt^3 |u_tt|
(2/9 dt^3 |u_tt| at w = 1), u_tt the second divided difference of the normal velocities of
the last three steps; the next dt is dt 0.8 (tol/err)^(1/3), within [0.2, 1.5] of the last.
A step that would end just short of t_stop is split in two equal ones (no sliver of a last
step, so that w stays <= 2 < 1 + sqrt 2, where variable-step BDF2 is zero-stable).

Adaptive dt (Euler schemes): the local error of Euler is dt^2/2 |du/dt|; with u_n^k the normal velocity of
step k, err_k = dt_k^2 / 2 max|u_n^k - u_n^{k-1}| / dt_{k-1} (no extra solve). A step with
err > tol is recomputed with a smaller dt; the next dt is dt 0.9 sqrt(tol/err), within
[0.2, 2] of the last one.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ..surface.curvature import topology
from ..surface.geometry import area_centroid, area_volume_and_gradients, min_angle_deg
from ..surface.helfrich import bending_force_density
from ..errors import SimulationError
from ..surface.mesh_quality import check_new_mesh
from ..bie.membrane import MembraneOperators, MembraneSolution, MembraneSolver, membrane_operators
from ..bie.layer_potentials import QuadratureConfig, assemble_layers
from ..bie.stresslet import stresslet_tensor


@dataclass
class Evaluation:
    """Velocity solve at one shape: the solution, the operators and the flow gradient used."""

    sol: MembraneSolution
    ops: MembraneOperators
    grad: np.ndarray
    S_tilde: np.ndarray          # stresslet (3, 3), not normalised

    @property
    def normal_velocity(self) -> np.ndarray:
        return np.einsum("ij,ij->i", self.sol.u, self.ops.normals)


class ShapeOperators:
    """Operators of one shape (single/double layer, membrane operators, bending force), built
    once and reused by every solve at that shape (a rejected step only refactorises)."""

    def __init__(self, v: np.ndarray, f: np.ndarray, lam: float, quad: QuadratureConfig,
                 bending_method: str = "fit", fit_ridge: float = 0.0, single_layer_dtype: str = "float32") -> None:
        self.v, self.f, self.lam = v, f, float(lam)
        self.S, self.K = assemble_layers(v, f, self.lam != 1.0, quad, np.dtype(single_layer_dtype).type)
        self.ops = membrane_operators(v, f, fit_ridge=fit_ridge)
        if bending_method == "fit":
            # helfrich.bending_force_density(method="fit") from the fit already made above
            fc = self.ops.fit
            self.fb = (4.0 * fc.K * fc.H - 4.0 * fc.H ** 3 - 2.0 * fc.laplacian_H)[:, None] * fc.normals
        else:
            self.fb = bending_force_density(v, f, method=bending_method)
        self._solvers: dict[float, MembraneSolver] = {}

    @classmethod
    def for_settings(cls, v: np.ndarray, f: np.ndarray, lam: float, settings: Any) -> "ShapeOperators":
        """The operators at (v, f) with a ``dynamics.SolverSettings``' quadrature, bending force,
        fit ridge and storage of S."""
        return cls(v, f, lam, settings.quadrature(), settings.bending_force, settings.fit_ridge,
                   settings.single_layer_dtype)

    def solver(self, dt_implicit: float, deflate: bool = True, gmres_rtol: float = 1e-9,
               lagged: Any = None) -> MembraneSolver:
        key = float(dt_implicit)
        if key not in self._solvers:
            self._solvers = {k: s for k, s in self._solvers.items() if k == 0.0}  # keep at most two
            self._solvers[key] = MembraneSolver(self.S, self.K, self.lam, self.ops, self.v, key, deflate, gmres_rtol,
                                                lagged=lagged if self.lam == 1.0 else None)
        self.last_solver = self._solvers[key]
        return self.last_solver

    def evaluate(self, grad: np.ndarray, dt_implicit: float = 0.0, deflate: bool = True,
                 gmres_rtol: float = 1e-9, lagged: Any = None, fb_extra: np.ndarray | None = None,
                 t_eval: float | None = None) -> Evaluation:
        """Velocity, tension and traction for u_inf = grad . (x - c), c the area centroid
        (``lagged``: a factorisation of an earlier shape to precondition with instead of
        refactorising; lam = 1 only;
        ``fb_extra`` (N, 3): a known traction added to the bending traction; ``t_eval``: the
        time of the solve, for the lagged solve's first guess)."""
        grad = np.asarray(grad, dtype=float)
        fb = self.fb if fb_extra is None else self.fb + fb_extra
        # The far field is taken about the vesicle's area centroid c: u_inf = grad . (x - c).
        # The uniform remainder grad . c would only translate the (force-free) vesicle, without
        # changing its shape or stress; the stagnation point is where the Stokes trap holds it.
        # Left in, round-off offsets of c grow as exp(Ca / (pi De)) within a half cycle (e^95 at
        # Ca = 300, De = 1: measured, the vesicle 2e5 radii out at t = 0.24 and the step set
        # by the translation's velocity ~6e7, dt ~1e-6).
        centre = area_centroid(self.v, self.ops.weights)
        sol = self.solver(dt_implicit, deflate, gmres_rtol, lagged).solve((self.v - centre) @ grad.T, fb, t_eval=t_eval)
        St = stresslet_tensor(self.v, self.ops.weights, sol.traction, sol.u, self.ops.normals, self.lam)
        return Evaluation(sol, self.ops, grad, St)


def area_volume_gradients(v: np.ndarray, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact nodal gradients (N, 3) of the mesh area and enclosed volume."""
    _, _, gA, gV = area_volume_and_gradients(v, f)
    return gA, gV


def project_area_volume(v: np.ndarray, f: np.ndarray, area0: float, volume0: float, iters: int = 3) -> np.ndarray:
    """Smallest displacement along the constraint gradients restoring area and volume (Newton)."""
    x = np.array(v, dtype=float)
    for _ in range(iters):
        area, vol, gA, gV = area_volume_and_gradients(x, f)   # one pass for all four
        dA = area0 - area
        dV = volume0 - vol
        if abs(dA) < 1e-15 * area0 and abs(dV) < 1e-15 * volume0:
            break
        M = np.array([[np.sum(gA * gA), np.sum(gA * gV)], [np.sum(gV * gA), np.sum(gV * gV)]])
        # least squares: near a sphere the two gradients are almost parallel (nu -> 1)
        a, b = np.linalg.lstsq(M, np.array([dA, dV]), rcond=1e-10)[0]
        x = x + a * gA + b * gV
    return x


def relax_tangential(v: np.ndarray, f: np.ndarray, normals: np.ndarray, fraction: float) -> np.ndarray:
    """Move each vertex a ``fraction`` of the way to its neighbours' mean, tangentially."""
    if fraction <= 0:
        return v
    topo = topology(len(v), f)
    N = len(v)
    deg = np.bincount(topo.i, minlength=N) + np.bincount(topo.j, minlength=N)
    s = np.zeros_like(v)
    for d in range(3):
        s[:, d] = np.bincount(topo.i, v[topo.j, d], N) + np.bincount(topo.j, v[topo.i, d], N)
    disp = s / deg[:, None] - v
    disp -= np.einsum("ij,ij->i", disp, normals)[:, None] * normals
    return v + fraction * disp


@dataclass
class StepperState:
    """Everything the time stepper carries from one step to the next (checkpointed)."""

    t: float
    vertices: np.ndarray
    dt: float                       # proposed next step
    area0: float
    volume0: float
    un_prev: np.ndarray | None = None
    dt_prev: float = 0.0
    vertices_prev: np.ndarray | None = None   # X^{n-1} (sbdf2)
    un_prev2: np.ndarray | None = None        # normal velocity of the step before (sbdf2)
    dt_prev2: float = 0.0
    steps: int = 0
    rejected: int = 0
    factorization: Any = None       # transient: last LU (rebuilt every settings.refactor_every steps)
    lagged_iterations: int = 0      # GMRES iterations of the last step's lagged solve (0: fresh LU)
    min_angle_deg: float = float("nan")   # smallest triangle angle of ``vertices`` (after a step)


@dataclass
class StepResult:
    """An accepted step: the evaluation it used (at time ``t_eval``: the start of an Euler
    step, the end of an sbdf2 step), the step taken and its error estimate."""

    evaluation: Evaluation
    dt: float
    error: float
    t_eval: float = 0.0


def _step_to_take(dt: float, remaining: float) -> tuple[float, bool]:
    """The step for proposal dt with ``remaining`` time left: all of it if it fits, half of it
    if it fits in two (no sliver of a last step), else dt. Returns (dt, last)."""
    if dt >= remaining:
        return remaining, True
    if remaining < 2.0 * dt:
        return 0.5 * remaining, False
    return dt, False


def _move_vertices(v: np.ndarray, f: np.ndarray, displacement: np.ndarray, normals: np.ndarray, grad: np.ndarray,
                   dt: float, state: StepperState, settings: Any) -> tuple[np.ndarray, np.ndarray]:
    """v + displacement, then the tangential relaxation and the area/volume projection;
    returns (new vertices, the history shift v + (x - (v + displacement))) or raises
    SimulationError if the new mesh is tangled (``mesh_quality.check_new_mesh``)."""
    x_moved = v + displacement
    x = x_moved
    if settings.relax_rate > 0:
        rate = np.abs(grad).max()
        x = relax_tangential(x, f, normals, min(0.5, settings.relax_rate * dt * (1.0 + rate)))
    x = project_area_volume(x, f, state.area0, state.volume0)
    check_new_mesh(v, x, f, state.area0, state.volume0, state.t, dt)
    return x, v + (x - x_moved)


MESH_RETRY_FACTOR = 0.25   # a step that tangles the mesh is retried with this fraction of dt


def _step_factor(tol: float, err: float, order: int, safety: float, max_growth: float) -> float:
    """dt_new / dt for a local error err ~ dt^(order + 1): safety (tol/err)^(1/(order+1)),
    within [0.2, max_growth]."""
    return min(max_growth, max(0.2, safety * (tol / max(err, 1e-300)) ** (1.0 / (order + 1))))


def _unresolved(state: "StepperState", dt: float, err: float, un: np.ndarray, v: np.ndarray, f: np.ndarray,
                tol: float) -> SimulationError:
    """The error control can no longer vouch for a step at dt_min: the step collapse of an
    unresolved shape (docs/solver.md)."""
    return SimulationError(state.t, dt, f"local error {err:.3g} > tol {tol:.3g} at dt_min "
                           f"(max |u_n| = {np.abs(un).max():.3g}, "
                           f"min angle {min_angle_deg(v, f):.3g} deg); the mesh does not resolve the shape")


def _checked_min_angle(x: np.ndarray, f: np.ndarray, t: float, dt: float, settings: Any) -> float:
    """The accepted mesh's smallest angle (deg); stop when it has degenerated (the quadrature
    no longer holds): without it, an unresolved shape crawls on with ever shorter, retried
    steps (measured: Ca 300 at level 2 ran > 10 minutes that way) instead of a clear error."""
    angle = min_angle_deg(x, f)
    if angle < settings.min_angle_stop_deg:
        raise SimulationError(t, dt, f"mesh degenerated: min angle {angle:.3g} deg < {settings.min_angle_stop_deg:g} "
                              f"deg (the mesh does not resolve the shape; a finer level may)")
    return angle


def take_step(state: StepperState, f: np.ndarray, grad_fn: Callable[[float], np.ndarray], lam: float,
              settings: Any, t_stop: float) -> tuple[StepperState, StepResult]:
    """Advance ``state`` by one accepted step (not beyond t_stop); returns the new state."""
    if settings.scheme == "sbdf2" and state.vertices_prev is not None and state.dt_prev > 0:
        return _take_bdf2_step(state, f, grad_fn, lam, settings, t_stop)
    v = state.vertices
    shape_ops = ShapeOperators.for_settings(v, f, lam, settings)
    semi = settings.scheme in ("semi-implicit", "sbdf2")
    grad = grad_fn(state.t)
    dt = min(state.dt, t_stop - state.t)
    last = dt >= t_stop - state.t
    shortened = t_stop - state.t < state.dt   # cut to land on t_stop
    err = 0.0
    lagged = _reusable_factorization(state, int(settings.refactor_every))
    while True:
        ev = shape_ops.evaluate(grad, settings.alpha() * dt if semi else 0.0, settings.deflate,
                                settings.gmres_rtol, lagged, t_eval=state.t)
        un = ev.normal_velocity
        if not np.all(np.isfinite(un)):
            raise SimulationError(state.t, dt, "non-finite velocity (the solve broke down)")
        if not settings.adaptive or state.un_prev is None:
            new_dt = state.dt if not settings.adaptive else min(settings.dt_max, state.dt * 1.25)
            break
        err = 0.5 * dt * dt * np.abs(un - state.un_prev).max() / state.dt_prev
        if err > settings.tol:
            if dt <= settings.dt_min:
                raise _unresolved(state, dt, err, un, v, f, settings.tol)
            dt = max(settings.dt_min, dt * _step_factor(settings.tol, err, 1, 0.9, 2.0))
            last = shortened = False
            state.rejected += 1
            continue
        new_dt = min(settings.dt_max, max(settings.dt_min, dt * _step_factor(settings.tol, err, 1, 0.9, 2.0)))
        if last and shortened:  # a step shortened to hit t_stop does not limit the next one
            new_dt = max(new_dt, state.dt)
        break
    while True:
        n = ev.ops.normals
        disp = dt * ev.sol.u if settings.mesh_motion == "material" else dt * un[:, None] * n
        try:
            x, v_hist = _move_vertices(v, f, disp, n, grad, dt, state, settings)   # v_hist: sbdf2 history
            break
        except SimulationError:
            # a step that tangles the mesh is not accepted: retry shorter (adaptive runs)
            if not settings.adaptive or dt <= settings.dt_min:
                raise
            dt = max(settings.dt_min, MESH_RETRY_FACTOR * dt)
            new_dt = min(new_dt, dt)
            last = shortened = False
            state.rejected += 1
            ev = shape_ops.evaluate(grad, settings.alpha() * dt if semi else 0.0, settings.deflate,
                                    settings.gmres_rtol, lagged, t_eval=state.t)
            un = ev.normal_velocity
    angle = _checked_min_angle(x, f, state.t, dt, settings)
    t_new = t_stop if last else state.t + dt
    bdf = settings.scheme == "sbdf2"
    new = StepperState(t=t_new, vertices=x, dt=new_dt, area0=state.area0, volume0=state.volume0,
                       un_prev=un, dt_prev=dt, steps=state.steps + 1, rejected=state.rejected,
                       factorization=shape_ops.last_solver.factorization,
                       lagged_iterations=_lagged_iterations(shape_ops), min_angle_deg=angle,
                       vertices_prev=v_hist if bdf else None, un_prev2=state.un_prev if bdf else None,
                       dt_prev2=state.dt_prev if bdf else 0.0)
    return new, StepResult(ev, dt, err, state.t)


REFACTOR_ITERATIONS = 12  # lagged GMRES iterations above which the next step refactorises


def _lagged_iterations(shape_ops: "ShapeOperators") -> int:
    solver = shape_ops.last_solver
    return int(solver.lagged_iterations) if solver.lagged else 0


def _reusable_factorization(state: StepperState, every: int) -> Any:
    """The last LU, to precondition this step's solve, unless a fresh one is due: every
    ``every`` steps (at step counts divisible by it, so checkpoints coincide with fresh LUs
    and a resumed run repeats the original), or when the last lagged solve needed more than
    REFACTOR_ITERATIONS GMRES iterations (the shape has moved too far from the LU's)."""
    if every <= 1 or state.steps % every == 0 or state.lagged_iterations > REFACTOR_ITERATIONS:
        return None
    return state.factorization


BDF2_SAFETY = 0.8        # next dt = dt * BDF2_SAFETY (tol/err)^(1/3), at most BDF2_MAX_GROWTH dt (measured:
BDF2_MAX_GROWTH = 1.5     # 0.9 and 2 rejected 37% of the steps at Ca 100 and 19% at Ca 28.8; 0.8 and 1.5: 21%, 12%, 9% fewer solves)


def bdf2_error_constant(omega: float) -> float:
    """C(w) of the local error C dt^3 |d3X/dt3| of variable-step BDF2 (2/9 at w = 1)."""
    return (1.0 + omega) ** 2 / (6.0 * omega * (1.0 + 2.0 * omega))


def _take_bdf2_step(state: StepperState, f: np.ndarray, grad_fn: Callable[[float], np.ndarray], lam: float,
                    settings: Any, t_stop: float) -> tuple[StepperState, StepResult]:
    """One accepted variable-step SBDF2 step (module docstring)."""
    v, dX = state.vertices, state.vertices - state.vertices_prev
    alpha = settings.alpha()
    proposal = min(state.dt, 2.0 * state.dt_prev)
    dt, last = _step_to_take(proposal, t_stop - state.t)
    shortened = dt < proposal
    lagged = _reusable_factorization(state, int(settings.refactor_every))
    err = 0.0
    while True:
        w = dt / state.dt_prev
        a0, a2 = (1.0 + 2.0 * w) / (1.0 + w), w * w / (1.0 + w)
        xe = v + w * dX
        shape_ops = ShapeOperators.for_settings(xe, f, lam, settings)
        ops = shape_ops.ops
        # B (X^{n+1} - X_e) = (dt/a0) B u + c_e B dX,  c_e = a2/a0 - w = -w (1 + w)/(1 + 2 w)
        c_e = -w * (1.0 + w) / (1.0 + 2.0 * w)
        fb_extra = (alpha * c_e) * (ops.Nm @ (ops.V @ dX.reshape(-1))).reshape(-1, 3)
        grad = grad_fn(state.t + dt)
        ev = shape_ops.evaluate(grad, alpha * dt / a0, settings.deflate, settings.gmres_rtol, lagged, fb_extra,
                                t_eval=state.t + dt)
        un = ev.normal_velocity
        if not np.all(np.isfinite(un)):
            raise SimulationError(state.t, dt, "non-finite velocity (the solve broke down)")
        if not settings.adaptive or state.un_prev2 is None or state.dt_prev2 <= 0:
            new_dt = state.dt if not settings.adaptive else min(settings.dt_max, dt * 1.25)
        else:
            # second divided difference of u_n over (t_{n-1}, t_n, t_{n+1})
            utt = 2.0 * ((un - state.un_prev) / dt - (state.un_prev - state.un_prev2) / state.dt_prev) / (dt + state.dt_prev)
            err = bdf2_error_constant(w) * dt ** 3 * np.abs(utt).max()
            fac = _step_factor(settings.tol, err, 2, BDF2_SAFETY, BDF2_MAX_GROWTH)
            if err > settings.tol:
                if dt <= settings.dt_min:
                    raise _unresolved(state, dt, err, un, v, f, settings.tol)
                dt = max(settings.dt_min, dt * fac)
                last = shortened = False
                state.rejected += 1
                continue
            new_dt = min(settings.dt_max, max(settings.dt_min, dt * fac))
        if last and shortened:  # cut to hit t_stop: keep the proposal, within w <= 2 of this step
            new_dt = min(max(new_dt, state.dt), 2.0 * dt)
        n = ev.ops.normals
        vel = ev.sol.u if settings.mesh_motion == "material" else un[:, None] * n
        # the relaxation re-parametrises the surface and the projection removes the
        # constraint's O(dt^2) error; neither is membrane motion, so the history is shifted
        # with them (v_hist): the next X^n - X^{n-1} holds only the motion (else order 1)
        try:
            x, v_hist = _move_vertices(v, f, (dt * vel + a2 * dX) / a0, n, grad, dt, state, settings)
            break
        except SimulationError:
            # a step that tangles the mesh is not accepted: retry shorter (adaptive runs)
            if not settings.adaptive or dt <= settings.dt_min:
                raise
            dt = max(settings.dt_min, MESH_RETRY_FACTOR * dt)
            last = shortened = False
            state.rejected += 1
    angle = _checked_min_angle(x, f, state.t, dt, settings)
    t_new = t_stop if last else state.t + dt
    new = StepperState(t=t_new, vertices=x, dt=new_dt, area0=state.area0, volume0=state.volume0,
                       un_prev=un, dt_prev=dt, steps=state.steps + 1, rejected=state.rejected,
                       factorization=shape_ops.last_solver.factorization,
                       lagged_iterations=_lagged_iterations(shape_ops), min_angle_deg=angle,
                       vertices_prev=v_hist, un_prev2=state.un_prev, dt_prev2=state.dt_prev)
    return new, StepResult(ev, dt, err, t_new)
