"""One time step of the vesicle shape: propose -> evaluate -> accept or reject -> move.

Every scheme (``schemes``) goes through the one loop of ``take_step``: a proposed dt; the
velocity solved where the scheme says (``bie.velocity.ShapeSystem``, built once per shape and
reused by retries at that shape); the step rejected and retried shorter when its error
estimate exceeds tol; the mesh moved (``mesh_motion``), and the step retried with
MESH_RETRY_FACTOR dt when that tangles the mesh (or, in remeshed runs, leaves a triangle angle
below ``min_angle_stop_deg``: the remesher repairs a mesh after the step, not one that has
degenerated), or shorter when it changed the area or volume by more than
``SolverSettings.conservation_tol`` before the projection (if set; by the order of the change in
dt measured between tries); with ``SolverSettings.order_drop_after``, an sbdf2 step that its
error estimate rejects that many times is retried as semi-implicit Euler; in remeshed runs, a
step that takes the smallest angle below ``RemeshSettings.step_angle_guard_deg`` (if set) is
retried with MESH_RETRY_FACTOR dt; with
``SolverSettings.step_ceiling``, an error rejection also caps the later steps (STEP_CEILING_RISE);
every retried solve is counted by its cause (error, mesh, conservation); the new state
returned, the input state left as it was. Factorisations of the reduced system are reused
across steps by the policy of ``bie.factorization``. Failures raise ``SimulationError``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..bie.factorization import reusable_factorization
from ..bie.velocity import Evaluation, ShapeSystem
from ..errors import SimulationError
from ..surface.ade import ADE
from ..surface.geometry import min_angle_deg
from .mesh_motion import checked_min_angle, move_vertices
from .schemes import MIN_STEP_FACTOR, Euler, scheme_for, step_factor
from .settings import SolverSettings

REJECTION_CAUSES = ("error", "mesh", "conservation")   # why a solve was retried (StepperState.rejected_<cause>)
MESH_RETRY_FACTOR = 0.25   # a step that tangles the mesh is retried with this fraction of dt
CONSERVATION_SAFETY = 0.8  # a step that changed area or volume by more than conservation_tol is retried
                           # with 0.8 (tol / change)^(1/p) dt, p its order in dt (conservation_factor)
CONSERVATION_ORDER_RANGE = (0.25, 2.0)   # the order measured between two retries is kept within this: right
                                         # after a remesh the change grows slower than dt (docs/solver.md)
STEP_CEILING_RISE = 1.01   # the step ceiling (SolverSettings.step_ceiling) rises by this per accepted step
MAX_ANGLE_GUARD_RETRIES = 3   # steps that wear the mesh below RemeshSettings.step_angle_guard_deg: then taken
MAX_CONSERVATION_RETRIES = 3   # then the step is taken (its change is in the trajectory): a change that does
                               # not shrink with dt must not stall the run at dt_min


def conservation_factor(conservation_tol: float, drift: float, order: float = 1.0) -> float:
    """dt_retry / dt after a step whose area or volume change before the projection, ``drift``,
    exceeded ``conservation_tol``: CONSERVATION_SAFETY (tol/drift)^(1/order), within
    [MIN_STEP_FACTOR, 0.9]; ``order``: how the change scales with dt (1 until two tries measure it,
    ``conservation_order``)."""
    return min(0.9, max(MIN_STEP_FACTOR, CONSERVATION_SAFETY * (conservation_tol / drift) ** (1.0 / order)))


def conservation_order(dt_before: float, drift_before: float, dt: float, drift: float) -> float:
    """The order p of drift ~ dt^p between two tries of one step, within CONSERVATION_ORDER_RANGE
    (a change that did not shrink gets the lowest order: the strongest cut)."""
    lo, hi = CONSERVATION_ORDER_RANGE
    if not (drift < drift_before and dt < dt_before):
        return lo
    return min(hi, max(lo, float(np.log(drift_before / drift) / np.log(dt_before / dt))))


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
    rejected: int = 0               # all retried solves: the three causes below
    rejected_error: int = 0         # the error estimate exceeded tol
    rejected_mesh: int = 0          # the step tangled the mesh (or, remeshed, wore it below the stop angle)
    rejected_conservation: int = 0  # the step changed area or volume by more than conservation_tol
    factorization: Any = field(default=None, repr=False)   # transient: the last LU (``bie.factorization``)
    lagged_iterations: int = 0      # GMRES iterations of the last step's lagged solve (0: fresh LU)
    min_angle_deg: float = float("nan")   # smallest triangle angle of ``vertices`` (after a step)
    faces: np.ndarray | None = None          # the mesh's triangles when remeshing changes them (else the stepper's)
    max_edge: float = float("nan")           # remeshing: the largest target edge (the starting mesh's mean edge)
    since_remesh: int = 0                    # remeshing: accepted steps since the last remesh (or the start)
    remesh_wait: int = 0                     # remeshing: extra steps before the next check (after remeshes that did not help)
    futile_angle_deg: float = float("nan")   # remeshing: the smallest angle at the last futile remesh (nan: none since)
    futile_remeshes: int = 0                 # remeshing: remeshes dropped as futile (``remeshing.futile``)
    resolution_slack: float = 1.0            # remeshing: how far the last remesh, held by max_vertices, left the
                                             # mesh off its size field (``remeshing.size_field_slack``; 1: met)
    err_prev: float = 0.0           # error estimate of the last accepted step (0: none; the PI step control)
    dt_ceiling: float = float("inf")   # the step ceiling (SolverSettings.step_ceiling; inf: none)

    def checkpoint(self) -> dict[str, Any]:
        """What a resumed run needs to repeat this one exactly (the LU is rebuilt: checkpoints
        fall on steps that refactorise)."""
        out: dict[str, Any] = {"t": self.t, "vertices": self.vertices, "dt": self.dt, "dt_prev": self.dt_prev,
                               "area0": self.area0, "volume0": self.volume0, "steps": self.steps,
                               "rejected": self.rejected, "rejected_error": self.rejected_error,
                               "rejected_mesh": self.rejected_mesh, "rejected_conservation": self.rejected_conservation,
                               "max_edge": self.max_edge, "since_remesh": self.since_remesh,
                               "remesh_wait": self.remesh_wait, "futile_angle_deg": self.futile_angle_deg,
                               "futile_remeshes": self.futile_remeshes, "resolution_slack": self.resolution_slack,
                               "err_prev": self.err_prev, "dt_ceiling": self.dt_ceiling}
        if self.faces is not None:
            out["faces"] = self.faces
        if self.un_prev is not None:
            out["un_prev"] = self.un_prev
        if self.vertices_prev is not None:   # sbdf2 history
            out["vertices_prev"] = self.vertices_prev
            out["dt_prev2"] = self.dt_prev2
            if self.un_prev2 is not None:
                out["un_prev2"] = self.un_prev2
        return out

    @classmethod
    def from_checkpoint(cls, ck: dict[str, Any]) -> "StepperState":
        """The state ``checkpoint`` wrote."""
        def opt(name: str, dtype: Any = None) -> np.ndarray | None:
            return np.asarray(ck[name], dtype=dtype) if name in ck else None
        return cls(t=float(ck["t"]), vertices=np.asarray(ck["vertices"], dtype=float), dt=float(ck["dt"]),
                   area0=float(ck["area0"]), volume0=float(ck["volume0"]), un_prev=opt("un_prev"),
                   dt_prev=float(ck["dt_prev"]), vertices_prev=opt("vertices_prev", float), un_prev2=opt("un_prev2"),
                   dt_prev2=float(ck["dt_prev2"]) if "dt_prev2" in ck else 0.0, steps=int(ck["steps"]),
                   rejected=int(ck["rejected"]), rejected_error=int(ck.get("rejected_error", 0)),
                   rejected_mesh=int(ck.get("rejected_mesh", 0)),
                   rejected_conservation=int(ck.get("rejected_conservation", 0)), faces=opt("faces", np.int64),
                   max_edge=float(ck.get("max_edge", float("nan"))), since_remesh=int(ck.get("since_remesh", 0)),
                   remesh_wait=int(ck.get("remesh_wait", 0)),
                   futile_angle_deg=float(ck.get("futile_angle_deg", float("nan"))),
                   futile_remeshes=int(ck.get("futile_remeshes", 0)),
                   resolution_slack=float(ck.get("resolution_slack", 1.0)),
                   err_prev=float(ck.get("err_prev", 0.0)), dt_ceiling=float(ck.get("dt_ceiling", float("inf"))))


@dataclass
class StepResult:
    """An accepted step: the evaluation it used (at time ``t_eval``: the start of an Euler
    step, the end of an sbdf2 step), the step taken and its error estimate."""

    evaluation: Evaluation
    dt: float
    error: float
    t_eval: float = 0.0
    area_change: float = 0.0     # relative area change of the step before the projection (``mesh_motion.MeshMove``)
    volume_change: float = 0.0   # relative volume change of the step before the projection


def shape_system(v: np.ndarray, f: np.ndarray, lam: float, settings: SolverSettings,
                 ade: ADE | None = None) -> ShapeSystem:
    """The boundary-integral system at (v, f) with the settings' quadrature, bending force,
    fit ridge, storage of S and K and mesh motion (the volume row); ``ade``: the membrane's ADE term."""
    return ShapeSystem(v, f, lam, settings.quadrature(), settings.bending_force, settings.fit_ridge,
                       settings.single_layer_dtype, settings.mesh_motion, ade, settings.double_layer_dtype)


def _unresolved(s: StepperState, dt: float, err: float, un: np.ndarray, f: np.ndarray, tol: float) -> SimulationError:
    """The error control can no longer vouch for a step at dt_min: the step collapse of an
    unresolved shape (docs/solver.md)."""
    return SimulationError(s.t, dt, f"local error {err:.3g} > tol {tol:.3g} at dt_min "
                           f"(max |u_n| = {np.abs(un).max():.3g}, "
                           f"min angle {min_angle_deg(s.vertices, f):.3g} deg); the mesh does not resolve the shape")


def take_step(s: StepperState, f: np.ndarray, grad_fn: Callable[[float], np.ndarray], lam: float,
              settings: SolverSettings, t_stop: float, ade: ADE | None = None) -> tuple[StepperState, StepResult]:
    """One accepted step from ``s`` (not beyond t_stop): (the new state, the step); ``ade``:
    the membrane's area-difference elasticity (None: Helfrich alone)."""
    scheme = scheme_for(settings, s)
    dt, last, shortened = scheme.propose(s, t_stop - s.t)
    lagged = reusable_factorization(s.factorization, s.steps, int(settings.refactor_every), s.lagged_iterations)
    err, judge, conservation_retries, error_retries, mesh_retries = 0.0, True, 0, 0, 0
    last_over: tuple[float, float] | None = None   # (dt, change) of the last try over conservation_tol
    dropped = False   # the step was retried as Euler (SolverSettings.order_drop_after)
    ceiling = s.dt_ceiling
    guard = settings.remesh_options.step_angle_guard_deg if settings.remesh else 0.0
    system, system_at, new_dt = None, None, s.dt
    while True:
        x_eval = scheme.shape_at(s, dt)
        t_eval = scheme.time_at(s, dt)
        grad = grad_fn(t_eval)
        try:
            if x_eval is not system_at:   # (an Euler retry solves at the same shape again)
                system, system_at = shape_system(x_eval, f, lam, settings, ade), x_eval
            ev = system.evaluate(grad, scheme.implicit_dt(s, dt), settings.deflate, settings.gmres_rtol, lagged,
                                 scheme.extra_traction(system, s, dt), t_eval=t_eval)
        except np.linalg.LinAlgError as exc:   # (a ValueError to Python: it must not pass for bad input)
            raise SimulationError(s.t, dt, f"linear algebra failed at this shape ({exc}); the mesh does not "
                                  "resolve it") from exc
        un = ev.normal_velocity
        if not np.all(np.isfinite(un)):
            raise SimulationError(s.t, dt, "non-finite velocity (the solve broke down)")
        if judge:
            estimate = scheme.error(s, un, dt) if settings.adaptive else None
            if estimate is not None and estimate > settings.tol:   # reject: retry shorter
                if dt <= settings.dt_min:
                    raise _unresolved(s, dt, estimate, un, f, settings.tol)
                if settings.step_ceiling is not None and not error_retries:   # the first rejected dt sets it
                    ceiling = min(ceiling, settings.step_ceiling * dt)
                dt = max(settings.dt_min, dt * step_factor(settings.tol, estimate, scheme.order, scheme.safety,
                                                           scheme.max_growth))
                last = shortened = False
                error_retries += 1
                if scheme.order == 2 and settings.order_drop_after and error_retries >= settings.order_drop_after:
                    scheme, dropped = Euler(settings, semi=True, keeps_history=True), True
                continue
            err = 0.0 if estimate is None else estimate
            new_dt = scheme.next_dt(s, dt, estimate, last and shortened)
        try:
            moved = move_vertices(s.vertices, f, scheme.displacement(s, ev, un, dt), ev.ops.normals, grad, dt,
                                  s.area0, s.volume0, s.t, settings.relax_rate)
            # remeshed runs: worn below the stop, the step is retried shorter (the remesher repairs after it)
            angle = (checked_min_angle(moved.vertices, f, s.t, dt, settings.min_angle_stop_deg)
                     if settings.remesh else None)
            retry = settings.adaptive and dt > settings.dt_min
            worn = (retry and angle is not None and angle < guard <= s.min_angle_deg
                    and mesh_retries < MAX_ANGLE_GUARD_RETRIES)
            bound = settings.conservation_tol
            drift = max(abs(moved.area_change), abs(moved.volume_change))
            if not (worn or (retry and bound is not None and drift > bound
                             and conservation_retries < MAX_CONSERVATION_RETRIES)):
                break
            if worn:   # too long a step for the remesher to follow the mesh: a shorter one
                factor = MESH_RETRY_FACTOR
                mesh_retries += 1
            else:
                order = 1.0 if last_over is None else conservation_order(*last_over, dt, drift)
                factor = conservation_factor(bound, drift, order)   # the constraints' linearisation failed
                last_over = (dt, drift)
                conservation_retries += 1
        except SimulationError:   # the step tangles the mesh: not accepted, retried shorter (adaptive runs)
            if not settings.adaptive or dt <= settings.dt_min:
                raise
            factor = MESH_RETRY_FACTOR
            mesh_retries += 1
        dt = max(settings.dt_min, factor * dt)
        last = shortened = False
        judge = scheme.judges_retried_steps
        if not judge:
            new_dt = min(new_dt, dt)
    if conservation_retries:   # the error estimate does not see what limited this step: do not grow past it
        new_dt = min(new_dt, dt)
    if settings.step_ceiling is not None:
        ceiling = ceiling if error_retries else ceiling * STEP_CEILING_RISE
        new_dt = min(new_dt, ceiling)
    x, v_hist = moved.vertices, moved.history
    if angle is None:   # (a fixed mesh: no later remesh repairs it, so the stop is a stop)
        angle = checked_min_angle(x, f, s.t, dt, settings.min_angle_stop_deg)
    t_new = t_stop if last else s.t + dt
    solver, hist = system.last_solver, scheme.keeps_history
    # after an order drop the velocities belong to other times than sbdf2's estimate assumes: it restarts
    un_kept, un_prev_kept = (None, None) if dropped else (un, s.un_prev if hist else None)
    new = StepperState(t=t_new, vertices=x, dt=new_dt, area0=s.area0, volume0=s.volume0, un_prev=un_kept, dt_prev=dt,
                       vertices_prev=v_hist if hist else None, un_prev2=un_prev_kept,
                       dt_prev2=s.dt_prev if hist else 0.0, steps=s.steps + 1,
                       rejected=s.rejected + error_retries + mesh_retries + conservation_retries,
                       rejected_error=s.rejected_error + error_retries, rejected_mesh=s.rejected_mesh + mesh_retries,
                       rejected_conservation=s.rejected_conservation + conservation_retries,
                       factorization=solver.factorization,
                       lagged_iterations=int(solver.lagged_iterations) if solver.lagged else 0, min_angle_deg=angle,
                       faces=s.faces, max_edge=s.max_edge, since_remesh=s.since_remesh + 1,
                       remesh_wait=s.remesh_wait, futile_angle_deg=s.futile_angle_deg,
                       futile_remeshes=s.futile_remeshes, resolution_slack=s.resolution_slack,
                       err_prev=0.0 if dropped else err if judge else s.err_prev, dt_ceiling=ceiling)
    return new, StepResult(ev, dt, err, t_new if scheme.evaluates_at_end else s.t, moved.area_change,
                           moved.volume_change)
