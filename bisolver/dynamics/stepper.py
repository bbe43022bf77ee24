"""Vesicle dynamics in an imposed linear flow: ``simulate`` (-> Trajectory), ``Stepper`` for
step-by-step use under an externally supplied velocity gradient, and ``SolverSettings``.

Non-dimensional: lengths by a, time by mu_out a^3 / kappa, flow gradients in units of
kappa / (mu_out a^3) (so a planar extension of capillary number Ca has grad = Ca diag(1,-1,0)).
Every field of ``SolverSettings`` is stored as an HDF5 attribute of the run.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..surface.geometry import enclosed_volume, min_angle_deg, total_area
from ..bie.layer_potentials import QuadratureConfig
from ..bie.stresslet import stresslet_coefficient
from ..blas_threads import single_threaded_blas
from .timestepping import ShapeOperators, StepperState, take_step

SCHEMES = ("semi-implicit", "explicit", "sbdf2")


@dataclass
class SolverSettings:
    """All numerical settings of a run (non-dimensional).

    scheme: "semi-implicit" (Euler, bending implicit), "sbdf2" (second-order semi-implicit
        BDF2, variable step; ``timestepping``) or "explicit" (Euler, reference).
    implicit_factor: alpha >= 1 in f_b(X + dt u) ~ f_b(X) + alpha dt B u (stabilisation: the
        scheme is stable for any dt if the true bending Jacobian J <= 2 alpha B mode by mode).
        None: 1 for the Euler schemes, 2 for sbdf2, where the extra (alpha - 1) B (X^{n+1} - X_e)
        is O(dt^2) and keeps the order (measured: largest stable fixed dt at level 2 rises from
        0.32 at alpha = 1 to 5.3 at alpha = 2).
    bending_force: "fit" (pointwise-convergent curvature fits) or "variational" (exact
        gradient of the discrete Helfrich energy per vertex area; ``helfrich``).
    fit_ridge: ridge on the degree-4 coefficients of the fit of H that gives Delta_s H
        (``curvature.fitted_curvature``; 0 = plain fits, the default). 1e-3 stabilises the
        anisotropic tips of level-4 vesicles through a flow reversal (with scheme
        "semi-implicit"; measured in docs/solver.md) at some accuracy on curved rims.
    tol: local error per step, max normal displacement error (units of a); adaptive only.
    min_angle_stop_deg: a run whose mesh has a triangle angle below this stops with
        SimulationError (the quadrature is not trusted there; 0 disables the check).
    dt_initial: first step (None: 1e-4 / (1 + Ca)); dt_min, dt_max bound the step.
    adaptive: error-controlled dt (False: every step is dt_initial).
    mesh_motion: "material" (vertices move with the membrane velocity u, default) or "normal"
        (u.n n only). Both add the tangential relaxation. Measured (docs/solver.md): in strong
        LAOE "normal" lets the tips' triangles degenerate and the run collapses after ~2
        cycles; "material" keeps them (the membrane is locally inextensible, so material
        triangles only shear, and the oscillating flow undoes most of the shear).
    relax_rate: tangential mesh relaxation rate (fraction per step relax_rate dt (1 + |E|)).
    deflate, gmres_rtol: Wielandt deflation and GMRES tolerance for lam != 1.
    n_duffy, near_levels, near_factor, mid_factor: quadrature (``operators.QuadratureConfig``).
        near_levels = 0 (Radon's 7 points on the near triangles too): measured at level 3 on
        the relaxed and a strongly deformed nu = 0.85 shape against a 4**3-subdivided
        reference, S and K applied to smooth densities are as accurate (the error, 2-9e-3,
        is the mid zone's and the vertex rule's) for 15% less assembly time.
    checkpoint_every: steps between HDF5 checkpoints (resume points).
    refactor_every: most steps between LU factorisations of the reduced system (1: every
        step); in between the last LU preconditions GMRES (lam = 1), and a step whose lagged
        solve needed > 12 iterations makes the next one refactorise. Must divide
        checkpoint_every (so that a resumed run repeats the original exactly).
    single_layer_dtype: storage of the dense single layer S, "float32" (default) or
        "float64". Every entry is computed in double and rounded once or twice (3e-8 of the
        largest entry); products with S sum in double. Each GMRES iteration streams S from
        memory, so single storage halves what an iteration costs (measured in docs/solver.md,
        with its effect on D and N1, far below the quadrature's 2-9e-3).
    """

    scheme: str = "sbdf2"
    implicit_factor: float | None = None
    bending_force: str = "fit"
    fit_ridge: float = 0.0
    tol: float = 2e-4
    dt_initial: float | None = None
    dt_min: float = 1e-9
    dt_max: float = 0.05
    min_angle_stop_deg: float = 2.0
    adaptive: bool = True
    mesh_motion: str = "material"
    relax_rate: float = 2.0
    deflate: bool = True
    gmres_rtol: float = 1e-9
    n_duffy: int = 6
    near_levels: int = 0
    near_factor: float = 1.5
    mid_factor: float = 3.0
    checkpoint_every: int = 25
    refactor_every: int = 25
    single_layer_dtype: str = "float32"

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {SCHEMES}, got {self.scheme!r}")
        if self.mesh_motion not in ("normal", "material"):
            raise ValueError(f"mesh_motion must be 'normal' or 'material', got {self.mesh_motion!r}")
        if not (np.isfinite(self.tol) and self.tol > 0):
            raise ValueError(f"tol must be a positive number, got {self.tol}")
        if self.dt_initial is not None and not (np.isfinite(self.dt_initial) and self.dt_initial > 0):
            raise ValueError(f"dt must be a positive number, got {self.dt_initial}")
        if not 0 < self.dt_min <= self.dt_max:
            raise ValueError(f"need 0 < dt_min <= dt_max, got {self.dt_min}, {self.dt_max}")
        if self.bending_force not in ("fit", "variational"):
            raise ValueError(f"bending_force must be 'fit' or 'variational', got {self.bending_force!r}")
        if not (np.isfinite(self.fit_ridge) and 0.0 <= self.fit_ridge <= 1.0):
            raise ValueError(f"fit_ridge must be in [0, 1], got {self.fit_ridge}")
        if self.implicit_factor is not None and not (np.isfinite(self.implicit_factor) and self.implicit_factor >= 1.0):
            raise ValueError(f"implicit_factor must be >= 1, got {self.implicit_factor}")
        if not (np.isfinite(self.min_angle_stop_deg) and 0 <= self.min_angle_stop_deg < 60):
            raise ValueError(f"min_angle_stop_deg must be in [0, 60), got {self.min_angle_stop_deg}")
        if self.relax_rate < 0:
            raise ValueError(f"relax_rate must be >= 0, got {self.relax_rate}")
        if int(self.checkpoint_every) < 1:
            raise ValueError(f"checkpoint_every must be >= 1, got {self.checkpoint_every}")
        if int(self.refactor_every) < 1 or int(self.checkpoint_every) % int(self.refactor_every):
            raise ValueError(f"refactor_every must be >= 1 and divide checkpoint_every ({self.checkpoint_every}), "
                             f"got {self.refactor_every}")
        if self.single_layer_dtype not in ("float32", "float64"):
            raise ValueError(f"single_layer_dtype must be 'float32' or 'float64', got {self.single_layer_dtype!r}")
        self.quadrature()  # validates the quadrature fields

    def alpha(self) -> float:
        """The implicit factor in use (``implicit_factor`` or the scheme's default)."""
        if self.implicit_factor is not None:
            return float(self.implicit_factor)
        return 2.0 if self.scheme == "sbdf2" else 1.0

    def quadrature(self) -> QuadratureConfig:
        return QuadratureConfig(self.n_duffy, self.near_levels, self.near_factor, self.mid_factor)

    def as_attrs(self) -> dict[str, Any]:
        return {f"solver_{k}": ("None" if v is None else v) for k, v in asdict(self).items()}


def _as_grad_fn(grad_u: Callable[[float], np.ndarray] | np.ndarray | Any) -> Callable[[float], np.ndarray]:
    """A flow object (with .grad), a function t -> (3, 3) or a constant (3, 3) array."""
    if hasattr(grad_u, "grad"):
        return grad_u.grad
    if callable(grad_u):
        def fn(t: float) -> np.ndarray:
            g = np.asarray(grad_u(t), dtype=float)
            if g.shape != (3, 3):
                raise ValueError(f"grad_u(t) must be (3, 3), got {g.shape}")
            return g
        return fn
    g = np.asarray(grad_u, dtype=float)
    if g.shape != (3, 3):
        raise ValueError(f"grad_u must be a (3, 3) array or a function of t, got shape {g.shape}")
    return lambda t: g


def _level_of(n_vertices: int) -> int:
    """Icosphere level with 10 4^L + 2 vertices (-1 if none)."""
    for L in range(10):
        if 10 * 4 ** L + 2 == n_vertices:
            return L
    return -1


@dataclass
class StepOutput:
    """State after ``Stepper.advance``: the vesicle at time t, the stresslet per unit volume
    S~/V (3, 3) of the last evaluated state (divide by the strain-rate scale to get S), the
    steps taken and the smallest triangle angle (degrees)."""

    vesicle: Any
    t: float
    stresslet_per_volume: np.ndarray
    steps: int
    min_angle_deg: float


@dataclass(frozen=True)
class StepperView:
    """Read-only state of a ``Stepper`` (CONTRACT.md).

    t: time of the current shape; vertices (N, 3) and faces (M, 3): the current mesh (read-only
    arrays); dt_next: the step the error control proposes next; steps, rejected: accepted and
    rejected steps so far; min_angle_deg: smallest triangle angle of the mesh (nan before the
    first step); stresslet_per_volume: S~/V (3, 3) of the last velocity solve, over the current
    volume (None before the first solve; divide by the strain-rate scale to get S).
    """

    t: float
    vertices: np.ndarray
    faces: np.ndarray
    dt_next: float
    steps: int
    rejected: int
    min_angle_deg: float
    stresslet_per_volume: np.ndarray | None


def _read_only(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


class Stepper:
    """Advance a vesicle under any velocity gradient, step by step (closed-loop use).

    ``Stepper(vesicle, lam, settings).advance(grad_u_fn, t0, t1)`` integrates from t0 to t1
    with the adaptive scheme (grad_u_fn: t -> (3, 3), or a constant array) and returns a
    ``StepOutput``; ``step(grad_u, t_stop)`` takes one accepted step; ``state`` is a read-only
    ``StepperView``. The step size proposed at the end of one call carries into the next, so
    many short calls (a control loop) cost about as much as one long one.
    """

    def __init__(self, vesicle: Any, lam: float = 1.0, settings: SolverSettings | None = None,
                 t0: float = 0.0) -> None:
        if not (np.isfinite(lam) and lam >= 0):
            raise ValueError(f"lam must be a finite number >= 0, got {lam}")
        if not np.isfinite(t0):
            raise ValueError(f"t0 must be a finite number, got {t0}")
        self.settings = settings or SolverSettings()
        self.lam = float(lam)
        self.faces = np.asarray(vesicle.faces, dtype=np.int64)
        v = np.asarray(vesicle.vertices, dtype=float).copy()
        dt0 = self.settings.dt_initial or 1e-4
        self._state = StepperState(t=float(t0), vertices=v, dt=dt0, area0=total_area(v, self.faces),
                                   volume0=enclosed_volume(v, self.faces))
        self._last_evaluation = None

    @property
    def state(self) -> StepperView:
        """The current state, read-only (``StepperView``)."""
        st, ev = self._state, self._last_evaluation
        stresslet = None if ev is None else ev.S_tilde / enclosed_volume(st.vertices, self.faces)
        return StepperView(st.t, _read_only(st.vertices), _read_only(self.faces), st.dt, st.steps, st.rejected,
                           st.min_angle_deg, stresslet)

    @property
    def last_evaluation(self):
        """The ``Evaluation`` of the last velocity solve (None before the first)."""
        return self._last_evaluation

    @property
    def vesicle(self):
        from ..surface.vesicle import Vesicle
        return Vesicle(vertices=self._state.vertices.copy(), faces=self.faces.copy())

    def evaluate(self, grad_u: Any, t: float | None = None):
        """Velocity solve at the current shape (no step): ``timestepping.Evaluation``."""
        t = self._state.t if t is None else t
        with single_threaded_blas():
            ev = ShapeOperators.for_settings(self._state.vertices, self.faces, self.lam, self.settings).evaluate(
                _as_grad_fn(grad_u)(t), 0.0, self.settings.deflate, self.settings.gmres_rtol)
        self._last_evaluation = ev
        return ev

    def step(self, grad_u: Any, t_stop: float):
        """One accepted step (not beyond t_stop); returns ``timestepping.StepResult``."""
        with single_threaded_blas():
            self._state, res = take_step(self._state, self.faces, _as_grad_fn(grad_u), self.lam, self.settings, t_stop)
        self._last_evaluation = res.evaluation
        return res

    def advance(self, grad_u_fn: Any, t0: float, t1: float) -> StepOutput:
        """Integrate from t0 to t1 (t1 > t0) under grad_u_fn."""
        if not (np.isfinite(t0) and np.isfinite(t1) and t1 > t0):
            raise ValueError(f"need finite t1 > t0, got t0 = {t0}, t1 = {t1}")
        fn = _as_grad_fn(grad_u_fn)
        self._state.t = float(t0)
        n0 = self._state.steps
        while self._state.t < t1 - 1e-14 * max(1.0, abs(t1)):
            self.step(fn, t1)
        ev = self._last_evaluation
        vol = enclosed_volume(self._state.vertices, self.faces)
        return StepOutput(self.vesicle, self._state.t, ev.S_tilde / vol, self._state.steps - n0,
                          min_angle_deg(self._state.vertices, self.faces))


def _checkpoint_state(writer, state: StepperState, next_snap: float) -> None:
    extra = {"dt": state.dt, "dt_prev": state.dt_prev, "area0": state.area0, "volume0": state.volume0,
             "steps": state.steps, "rejected": state.rejected, "next_snapshot": next_snap}
    if state.un_prev is not None:
        extra["un_prev"] = state.un_prev
    if state.vertices_prev is not None:   # sbdf2 history
        extra["vertices_prev"] = state.vertices_prev
        extra["dt_prev2"] = state.dt_prev2
        if state.un_prev2 is not None:
            extra["un_prev2"] = state.un_prev2
    writer.write_checkpoint(state.t, state.vertices, **extra)


def simulate(vesicle: Any, flow: Any, lam: float = 1.0, t_end: float = 1.0, dt: float | None = None,
             scheme: str | None = None, tol: float | None = None, output: str | Path | None = None,
             snapshot_every: float | None = None, progress: bool = False, settings: SolverSettings | None = None,
             resume: bool = False, max_steps: int | None = None):
    """Simulate ``vesicle`` in ``flow`` (a ``flows.LinearFlow``) from t = 0 to t_end.

    lam: viscosity ratio mu_in / mu_out (>= 0). dt: fixed step (turns adaptivity off) or,
    with ``tol``, only the first step. scheme/tol override ``settings``. output: HDF5 path,
    written incrementally with a checkpoint every ``settings.checkpoint_every`` steps;
    resume=True continues a killed run from its last checkpoint (same result as an
    uninterrupted run). snapshot_every: time between shape snapshots (None: first and last).
    max_steps: stop after this many steps (as if killed; for tests of resume).
    Returns a ``Trajectory`` with one row per accepted step plus t = 0 and t_end.
    """
    from .trajectory import Trajectory, TrajectoryWriter, read_checkpoint

    s = settings or SolverSettings()
    kw = {k.name: getattr(s, k.name) for k in fields(s)}
    if scheme is not None:
        kw["scheme"] = scheme
    if tol is not None:
        kw["tol"] = tol
    if dt is not None:
        kw["dt_initial"] = dt
        if tol is None:
            kw["adaptive"] = False
    s = SolverSettings(**kw)
    if not (np.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be a positive number, got {t_end}")
    if not (np.isfinite(lam) and lam >= 0):
        raise ValueError(f"lam must be a finite number >= 0, got {lam}")
    if snapshot_every is not None and not (np.isfinite(snapshot_every) and snapshot_every > 0):
        raise ValueError(f"snapshot_every must be a positive number, got {snapshot_every}")
    if resume and output is None:
        raise ValueError("resume=True needs the output path of the run to continue")

    faces = np.asarray(vesicle.faces, dtype=np.int64)
    v0 = np.asarray(vesicle.vertices, dtype=float)
    Ca = float(getattr(flow, "Ca", 1.0)) or 1.0
    grad_fn = _as_grad_fn(flow)
    ca_x = flow.Ca_x if hasattr(flow, "Ca_x") else (lambda t: float(grad_fn(t)[0, 0]))
    desc = flow.describe() if hasattr(flow, "describe") else {"flow": "LinearFlow", "Ca": Ca, "De": 0.0}
    nu0 = 3.0 * enclosed_volume(v0, faces) * np.sqrt(4 * np.pi) / total_area(v0, faces) ** 1.5
    attrs = {"nu": nu0, "Ca": desc.get("Ca", Ca), "De": desc.get("De", 0.0), "lam": float(lam),
             "level": _level_of(len(v0)), "flow": desc.get("flow", "LinearFlow"), "t_end": float(t_end)}
    attrs.update(s.as_attrs())

    stepper = Stepper(vesicle, lam, s)
    if s.dt_initial is None:
        stepper._state.dt = 1e-4 / (1.0 + Ca)
    from ..surface.vesicle import Vesicle
    traj = Trajectory.empty(attrs, faces)
    writer = None
    next_snap = 0.0
    resumed = False
    if output is not None:
        output = Path(output)
        if resume and output.exists():
            ck = read_checkpoint(output)
            if ck is not None:
                writer, old = TrajectoryWriter.resume(output)
                writer.truncate(int(ck["n_rows"]), int(ck["n_shapes"]))
                old = Trajectory.from_hdf5(output)
                traj.rows = old.rows
                traj.shape_t, traj.shape_vertices = old.shape_t, old.shape_vertices
                st = stepper._state
                st.t, st.vertices = float(ck["t"]), np.asarray(ck["vertices"], dtype=float)
                st.dt, st.dt_prev = float(ck["dt"]), float(ck["dt_prev"])
                st.area0, st.volume0 = float(ck["area0"]), float(ck["volume0"])
                st.steps, st.rejected = int(ck["steps"]), int(ck["rejected"])
                st.un_prev = np.asarray(ck["un_prev"]) if "un_prev" in ck else None
                st.vertices_prev = np.asarray(ck["vertices_prev"], dtype=float) if "vertices_prev" in ck else None
                st.un_prev2 = np.asarray(ck["un_prev2"]) if "un_prev2" in ck else None
                st.dt_prev2 = float(ck["dt_prev2"]) if "dt_prev2" in ck else 0.0
                next_snap = float(ck["next_snapshot"])
                resumed = True
        if writer is None:
            writer = TrajectoryWriter(output, attrs, faces, mode="w")

    def record(t: float, x: np.ndarray, ev) -> None:
        vol = enclosed_volume(x, faces)
        S = stresslet_coefficient(ev.S_tilde, Ca, vol)
        ves = Vesicle(vertices=x, faces=faces)
        traj.append(t, vesicle=ves, S=S, Ca_x=ca_x(t))
        if writer is not None:
            writer.append(t, vesicle=ves, S=S, Ca_x=ca_x(t))

    def snapshot(t: float, x: np.ndarray) -> None:
        traj.add_shape(t, x)
        if writer is not None:
            writer.add_shape(t, x)

    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=float(t_end), unit="t", bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} [{elapsed}<{remaining}]{postfix}")
        bar.update(stepper._state.t)
    min_angle = min_angle_deg(stepper._state.vertices, faces)
    try:
        if not resumed and writer is not None:
            _checkpoint_state(writer, stepper._state, next_snap)  # a run killed at once resumes from t = 0
        steps_here = 0
        while stepper._state.t < t_end - 1e-12 * t_end:
            if max_steps is not None and steps_here >= max_steps:
                return traj
            t, x = stepper._state.t, stepper._state.vertices
            res = stepper.step(grad_fn, t_end)
            steps_here += 1
            if res.t_eval > t:   # sbdf2: the evaluation belongs to the end of the step
                record(stepper._state.t, stepper._state.vertices, res.evaluation)
            else:
                record(t, x, res.evaluation)
            if snapshot_every is not None and t >= next_snap - 1e-12:
                snapshot(t, x)
                next_snap = t + snapshot_every
            elif snapshot_every is None and t == 0.0:
                snapshot(t, x)
            st = stepper._state
            min_angle = min(min_angle, st.min_angle_deg)   # measured by the step
            if writer is not None and st.steps % s.checkpoint_every == 0:
                _checkpoint_state(writer, st, next_snap)
            if bar is not None:
                A, V = total_area(st.vertices, faces), enclosed_volume(st.vertices, faces)
                D = traj.rows[-1]["D"]
                bar.set_postfix_str(f"t={st.t:.4g} dt={res.dt:.2e} D={D:+.4f} "
                                    f"dA={A / st.area0 - 1:+.1e} dV={V / st.volume0 - 1:+.1e}", refresh=False)
                bar.update(st.t - t)
        # final state: a velocity solve at t_end for its stresslet (checkpoint first, so that
        # resuming a finished run rewrites the same last row instead of adding one)
        if writer is not None:
            _checkpoint_state(writer, stepper._state, next_snap)
        if not (traj.rows and traj.rows[-1]["t"] >= t_end):   # sbdf2 has recorded t_end already
            ev = stepper.evaluate(grad_fn, t_end)
            record(t_end, stepper._state.vertices, ev)
        snapshot(t_end, stepper._state.vertices)
        traj.attrs["min_angle_deg"] = float(min_angle)
        traj.attrs["steps"] = int(stepper._state.steps)
        traj.attrs["rejected_steps"] = int(stepper._state.rejected)
        if writer is not None:
            writer.write_final(stepper._state.vertices)
            writer.h.attrs["min_angle_deg"] = float(min_angle)
            writer.h.attrs["steps"] = int(stepper._state.steps)
            writer.h.attrs["rejected_steps"] = int(stepper._state.rejected)
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
    return traj
