"""``simulate``: a vesicle in an imposed linear flow from t = 0 to t_end, as a ``Trajectory``.

The run is a ``Stepper`` driven to t_end; its steps are recorded by sinks that share one
interface (``append`` a row, ``add_shape`` a snapshot): the in-memory ``Trajectory`` and, with
``output``, the incremental HDF5 ``TrajectoryWriter``, which also keeps the checkpoints that
``resume`` continues from (a resumed run repeats an uninterrupted one exactly). Units: lengths
by a, time by mu_out a^3 / kappa.
"""
from __future__ import annotations

import json
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import numpy as np

from ..bie.stresslet import stresslet_coefficient
from ..errors import SimulationError, short_repr
from ..surface.geometry import enclosed_volume, min_angle_deg, reduced_volume, total_area
from ..surface.mesh import icosphere_level
from ..surface.vesicle import Vesicle
from .settings import SolverSettings
from .stepper import Stepper, as_grad_fn
from .trajectory import Trajectory, TrajectoryWriter, checkpoint_of


def _settings(settings: SolverSettings | None, scheme: str | None, tol: float | None,
              dt: float | None, remesh: bool | None = None) -> SolverSettings:
    """``settings`` with simulate's shortcuts applied: dt alone fixes the step, with tol it is the first."""
    kw = {k.name: getattr(settings or SolverSettings(), k.name) for k in fields(SolverSettings)}
    if remesh is not None:
        kw["remesh"] = bool(remesh)
    if scheme is not None:
        kw["scheme"] = scheme
    if tol is not None:
        kw["tol"] = tol
    if dt is not None:
        kw["dt_initial"] = dt
        if tol is None:
            kw["adaptive"] = False
    return SolverSettings(**kw)


def _check_numbers(**values: Any) -> None:
    """Each value a real number of sensible size (t_end and lam always; the others unless None)."""
    for name, value in values.items():
        if (value is not None or name in ("t_end", "lam")) and (
                isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))):
            raise TypeError(f"{name} must be a number, got {type(value).__name__} {short_repr(value)}")
        if isinstance(value, int) and abs(value) > 2 ** 53:      # (numpy cannot take it as a number)
            raise ValueError(f"{name} must be a number of sensible size, got {short_repr(value)}")


def _check_arguments(t_end: float, lam: float, snapshot_every: float | None, resume: bool, output: Any) -> None:
    if not (np.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be a positive number, got {t_end}")
    if not (np.isfinite(lam) and lam >= 0):
        raise ValueError(f"lam must be a finite number >= 0, got {lam}")
    if snapshot_every is not None and not (np.isfinite(snapshot_every) and snapshot_every > 0):
        raise ValueError(f"snapshot_every must be a positive number, got {snapshot_every}")
    if resume and output is None:
        raise ValueError("resume=True needs the output path of the run to continue")


def _run_attributes(vesicle: Any, flow: Any, Ca: float, lam: float, t_end: float, s: SolverSettings) -> dict[str, Any]:
    """The physics and settings of the run (root attributes of its file, CONTRACT.md)."""
    faces, v0 = np.asarray(vesicle.faces, dtype=np.int64), np.asarray(vesicle.vertices, dtype=float)
    desc = flow.describe() if hasattr(flow, "describe") else {"flow": "LinearFlow", "Ca": Ca, "De": 0.0}
    attrs = {"nu": reduced_volume(total_area(v0, faces), enclosed_volume(v0, faces)), "Ca": desc.get("Ca", Ca),
             "De": desc.get("De", 0.0), "lam": float(lam), "level": icosphere_level(len(v0)),
             "flow": desc.get("flow", "LinearFlow"), "t_end": float(t_end)}
    ade = getattr(vesicle, "ade", None)
    if ade is not None:
        attrs.update(ade_alpha=ade.alpha, ade_delta_a0=ade.delta_a0)
    attrs.update(s.as_attrs())
    return attrs


class _Recorder:
    """Rows and snapshots of the run into every sink (the Trajectory, the HDF5 writer)."""

    def __init__(self, sinks: list, Ca: float, ca_x: Any, snapshot_every: float | None, next_snapshot: float,
                 variable_mesh: bool) -> None:
        self.sinks, self.Ca, self.ca_x = sinks, Ca, ca_x
        self.snapshot_every, self.next_snapshot = snapshot_every, next_snapshot
        self.variable_mesh = variable_mesh

    def row(self, t: float, x: np.ndarray, faces: np.ndarray, ev: Any, step: Any = None) -> None:
        """The shape (x, faces) at time t and the stresslet coefficient of the evaluation ev;
        ``step`` (a StepResult) adds its area/volume change before projection."""
        S = stresslet_coefficient(ev.S_tilde, self.Ca, enclosed_volume(x, faces))
        ves = Vesicle(vertices=x, faces=faces)
        change = None if step is None else (step.area_change, step.volume_change)
        for sink in self.sinks:
            sink.append(t, vesicle=ves, S=S, Ca_x=self.ca_x(t), step_change=change)

    def snapshot(self, t: float, x: np.ndarray, faces: np.ndarray) -> None:
        for sink in self.sinks:
            sink.add_shape(t, x, faces if self.variable_mesh else None)

    def remeshes(self, events: list) -> None:
        for ev in events:
            for sink in self.sinks:
                sink.add_remesh(asdict(ev))

    def after_step(self, t: float, x: np.ndarray, faces: np.ndarray) -> None:
        """Snapshot the shape x at t (the start of the step just taken) when one is due."""
        if self.snapshot_every is not None and t >= self.next_snapshot - 1e-12:
            self.snapshot(t, x, faces)
            self.next_snapshot = t + self.snapshot_every
        elif self.snapshot_every is None and t == 0.0:
            self.snapshot(t, x, faces)


class _Progress:
    """tqdm bar over simulated time with t, dt, D and the area/volume drift."""

    def __init__(self, t_end: float, t0: float) -> None:
        from tqdm.auto import tqdm   # a widget bar in a notebook, text in a terminal
        self.bar = tqdm(total=float(t_end), unit="t",
                        bar_format="{l_bar}{bar}| {n:.4g}/{total:.4g} [{elapsed}<{remaining}]{postfix}")
        self.bar.update(t0)

    def update(self, st: Any, faces: np.ndarray, t_before: float, dt: float, D: float, area0: float,
               volume0: float) -> None:
        A, V = total_area(st.vertices, faces), enclosed_volume(st.vertices, faces)
        self.bar.set_postfix_str(f"t={st.t:.4g} dt={dt:.2e} D={D:+.4f} "
                                 f"dA={A / area0 - 1:+.1e} dV={V / volume0 - 1:+.1e}", refresh=False)
        self.bar.update(st.t - t_before)

    def close(self) -> None:
        self.bar.close()


RESUME_MUST_MATCH = ("flow", "Ca", "De", "lam", "level", "nu")   # and every solver_* and ade_* attribute
# what a run written before a setting existed did, where the setting's default does otherwise
BEFORE_THE_SETTING = {"solver_double_layer_dtype": "float64"}


def _plain(a: Any) -> Any:
    """An HDF5 attribute as a plain Python value (for comparison and messages)."""
    if isinstance(a, (bytes, np.bytes_)):
        return a.decode()
    return a.item() if isinstance(a, np.generic) else a


def _same_value(a: Any, b: Any) -> bool:
    a, b = _plain(a), _plain(b)
    if isinstance(a, (int, float, np.integer, np.floating)) and isinstance(b, (int, float, np.integer, np.floating)):
        return bool(np.isclose(float(a), float(b), rtol=1e-9, atol=1e-12))
    return str(a) == str(b)


def _json_dict(a: Any) -> dict | None:
    """A JSON-object attribute (``SolverSettings.as_attrs`` stores nested settings so) as a dict, else None."""
    a = _plain(a)
    if isinstance(a, str) and a.startswith("{"):
        try:
            out = json.loads(a)
        except ValueError:
            return None
        return out if isinstance(out, dict) else None
    return None


def _default_of(key: str) -> Any:
    """What a run whose file lacks the ``solver_<field>`` attribute ran with: the field's default,
    or ``BEFORE_THE_SETTING`` where the default has changed since (None for any other key)."""
    if key in BEFORE_THE_SETTING:
        return BEFORE_THE_SETTING[key]
    return SolverSettings().as_attrs().get(key) if key.startswith("solver_") else None


def run_setting(attrs: dict, name: str) -> Any:
    """The value of the SolverSettings field ``name`` that the run with HDF5 attributes ``attrs``
    used (absent: what runs before the setting existed used)."""
    key = f"solver_{name}"
    return _plain(attrs[key]) if key in attrs else _default_of(key)


def _same_setting(key: str, old: dict, new: Any) -> bool:
    """Whether the file's ``key`` (absent: written before that setting existed) matches ``new``.
    A setting the file predates must be at the behaviour before it: its default (a setting
    added to SolverSettings or RemeshSettings defaults so) or ``BEFORE_THE_SETTING``; in a
    nested settings dict the same holds per field."""
    default = _default_of(key)
    if key not in old:
        return default is not None and _same_value(default, new)
    was, now, base = _json_dict(old[key]), _json_dict(new), _json_dict(default)
    if was is not None and now is not None and base is not None:
        return all((_same_value(was[k], v) if k in was else k in base and _same_value(base[k], v))
                   for k, v in now.items()) and set(was) <= set(now)
    return _same_value(old[key], new)


def _verify_resume(output: Path, h: Any, attrs: dict, ck: dict, faces: np.ndarray) -> None:
    """Refuse to continue the run in ``output`` (open as h) with other physics or settings than
    it was started with (a resumed run must repeat the uninterrupted one), naming the difference.
    A file written before a setting existed is continued when the run keeps that setting at its
    default (``_same_setting``)."""
    old = dict(h.attrs)
    for key in sorted(k for k in old if k.startswith("ade_") and k not in attrs):
        raise ValueError(f"resume: the run in {output} has {key} = {_plain(old[key])!r} and this vesicle has no ADE; "
                         "resume with the run's own membrane or start a new file")
    for key in RESUME_MUST_MATCH + tuple(sorted(k for k in attrs if k.startswith(("solver_", "ade_")))):
        if not _same_setting(key, old, attrs[key]):
            was = (repr(_plain(old[key])) if key in old else "missing" if _default_of(key) is None else
                   f"missing: the file predates it, so its run had the default {_plain(_default_of(key))!r}")
            raise ValueError(f"resume: {key} = {_plain(attrs[key])!r} differs from the run in {output} "
                             f"({key} = {was}); resume with the run's own parameters or start a new file")
    old_faces = h["shapes/faces"][:] if "shapes/faces" in h else None
    same = [np.array_equal(m, faces) for m in (old_faces, ck.get("faces")) if m is not None]
    if not any(same):   # the run's first mesh, or (remeshed runs) the checkpoint's
        raise ValueError(f"resume: the vesicle's mesh differs from the run's in {output}")
    if float(ck["t"]) > attrs["t_end"] * (1 + 1e-12):
        raise ValueError(f"resume: {output} is already at t = {float(ck['t']):.6g}, beyond t_end = "
                         f"{attrs['t_end']:.6g}; ask for at least as long a run")


def _open_output(output: Path, resume: bool, attrs: dict, faces: np.ndarray, stepper: Stepper,
                 traj: Trajectory) -> tuple[TrajectoryWriter, float | None]:
    """The run's writer; on resume, the stepper and traj restored from the file's checkpoint.
    Returns (writer, the next snapshot time if resumed, else None)."""
    if not (resume and output.exists()):
        return TrajectoryWriter(output, attrs, faces, mode="w", variable_mesh=bool(attrs.get("solver_remesh"))), None
    writer = TrajectoryWriter(output, mode="a")   # the lock first: nobody else writes it meanwhile
    try:
        ck = checkpoint_of(writer.h)
        if ck is None:
            raise ValueError(f"resume: {output} has no checkpoint (not a run written by bisolver.simulate); "
                             "refusing to overwrite it")
        _verify_resume(output, writer.h, attrs, ck, faces)
    except BaseException:
        writer.close()
        raise
    writer.h.attrs["t_end"] = attrs["t_end"]   # the run may be extended
    writer.truncate(int(ck["n_rows"]), int(ck["n_shapes"]), int(ck.get("n_remesh", 0)))
    old = Trajectory.from_hdf5(output)
    traj.rows, traj.shape_t, traj.shape_vertices = old.rows, old.shape_t, old.shape_vertices
    traj.shape_faces, traj.remesh_events = old.shape_faces, old.remesh_events
    stepper.restore(ck)
    return writer, float(ck["next_snapshot"])


def _write_checkpoint(writer: TrajectoryWriter, stepper: Stepper, next_snapshot: float) -> None:
    ck = stepper.checkpoint()
    writer.write_checkpoint(ck.pop("t"), ck.pop("vertices"), next_snapshot=next_snapshot, **ck)


def simulate(vesicle: Any, flow: Any, lam: float = 1.0, t_end: float = 1.0, dt: float | None = None,
             scheme: str | None = None, tol: float | None = None, output: str | Path | None = None,
             snapshot_every: float | None = None, progress: bool = False, settings: SolverSettings | None = None,
             resume: bool = False, max_steps: int | None = None, remesh: bool | None = None) -> Trajectory:
    """Simulate ``vesicle`` in ``flow`` (a ``flows.LinearFlow``) from t = 0 to t_end.

    lam: viscosity ratio mu_in / mu_out (>= 0). dt: fixed step (turns adaptivity off) or,
    with ``tol``, only the first step. scheme/tol override ``settings``. output: HDF5 path,
    written incrementally with a checkpoint every ``settings.checkpoint_every`` steps;
    resume=True continues a killed run from its last checkpoint (same result as an
    uninterrupted run). snapshot_every: time between shape snapshots (None: first and last).
    max_steps: stop after this many steps (as if killed; for tests of resume). remesh: the
    mesh follows the shape (``dynamics.remeshing``; None: ``settings.remesh``, off by default);
    its remeshes are in ``Trajectory.remesh``.
    Returns a ``Trajectory`` with one row per accepted step plus t = 0 and t_end.
    A ``bisolver.Droplet`` (``make_droplet``) is moved by the drop's law instead
    (``dynamics.droplet_run``: drop units, flow.Ca the drop capillary number; dt, tol,
    snapshot_every, progress and output, written when the run ends, apply).
    """
    _check_numbers(t_end=t_end, lam=lam, dt=dt, tol=tol, snapshot_every=snapshot_every)
    if getattr(vesicle, "model", None) == "droplet":
        return _simulate_droplet(vesicle, flow, lam, t_end, dt, tol, output, snapshot_every, progress, bool(remesh),
                                 scheme=scheme, settings=settings, resume=resume, max_steps=max_steps)
    s = _settings(settings, scheme, tol, dt, remesh)
    _check_arguments(t_end, lam, snapshot_every, resume, output)
    faces = np.asarray(vesicle.faces, dtype=np.int64)
    Ca = float(getattr(flow, "Ca", 1.0)) or 1.0
    grad_fn = as_grad_fn(flow)
    ca_x = flow.Ca_x if hasattr(flow, "Ca_x") else (lambda t: float(grad_fn(t)[0, 0]))
    attrs = _run_attributes(vesicle, flow, Ca, lam, t_end, s)
    stepper = Stepper(vesicle, lam, s, Ca=Ca)
    traj = Trajectory.empty(attrs, faces)
    writer, next_snapshot = (None, None) if output is None else _open_output(Path(output), resume, attrs, faces,
                                                                             stepper, traj)
    resumed = next_snapshot is not None
    rec = _Recorder([traj] + ([writer] if writer is not None else []), Ca, ca_x, snapshot_every,
                    next_snapshot or 0.0, s.remesh)
    bar = _Progress(t_end, stepper.state.t) if progress else None
    try:
        if writer is not None and not resumed:
            _write_checkpoint(writer, stepper, rec.next_snapshot)   # a run killed at once resumes from t = 0
        min_angle = _run_steps(stepper, grad_fn, t_end, rec, writer, bar, traj, max_steps)
        if min_angle is None:   # stopped at max_steps
            return traj
        _finish(stepper, grad_fn, t_end, rec, writer, traj, min_angle)
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
    return traj


def _simulate_droplet(drop: Any, flow: Any, lam: float, t_end: float, dt: float | None, tol: float | None,
                      output: str | Path | None, snapshot_every: float | None, progress: bool, remesh: bool,
                      **vesicle_only: Any):
    """simulate() for a Droplet: the options of the vesicle solver are refused by name; ``remesh``:
    the drop's mesh follows its shape (``droplet_run.DROPLET_REMESH``)."""
    from .droplet_run import DROPLET_REMESH, DropletSettings, simulate_droplet
    given = [k for k, v in vesicle_only.items() if v not in (None, False)]
    if given:
        raise ValueError(f"{', '.join(given)}: not available for a droplet (its run takes dt, tol, snapshot_every, "
                         "progress, output and remesh)")
    from .. import files
    if output is not None:
        files.check_output_path(Path(output), "output")
    kw = {k: v for k, v in (("tol", tol), ("dt_initial", dt), ("remesh", DROPLET_REMESH if remesh else None))
          if v is not None}
    traj = simulate_droplet(drop, flow, lam, t_end, DropletSettings(**kw), snapshot_every, progress)
    if output is not None:
        with files.atomic_write(output) as tmp:     # complete or absent
            traj.to_hdf5(tmp)
    return traj


def _run_steps(stepper: Stepper, grad_fn: Any, t_end: float, rec: _Recorder, writer: TrajectoryWriter | None,
               bar: _Progress | None, traj: Trajectory, max_steps: int | None) -> float | None:
    """Step to t_end, recording each step; returns the smallest mesh angle met (None: max_steps hit)."""
    min_angle = min_angle_deg(stepper.state.vertices, stepper.faces)
    every = stepper.settings.checkpoint_every
    steps_here = 0
    while stepper.state.t < t_end - 1e-12 * t_end:
        if max_steps is not None and steps_here >= max_steps:
            return None
        before, n_remeshes = stepper.state, len(stepper.remesh_events)
        try:
            res = stepper.step(grad_fn, t_end)
        except ValueError as exc:   # the inputs were checked before the loop: this is the solver's failure
            st = stepper.state
            raise SimulationError(st.t, st.dt_next, f"internal error in the step ({str(exc)[:200]})") from exc
        steps_here += 1
        st = stepper.state
        if res.t_eval > before.t:   # sbdf2: the evaluation belongs to the end of the step
            rec.row(st.t, st.vertices, st.faces, res.evaluation, res)
        else:
            rec.row(before.t, before.vertices, before.faces, res.evaluation, res)
        rec.after_step(before.t, before.vertices, before.faces)
        rec.remeshes(stepper.remesh_events[n_remeshes:])
        min_angle = min(min_angle, st.min_angle_deg)   # measured by the step
        if writer is not None and st.steps % every == 0:
            _write_checkpoint(writer, stepper, rec.next_snapshot)
        if bar is not None:
            bar.update(st, st.faces, before.t, res.dt, traj.rows[-1]["D"], st.area0, st.volume0)
    return min_angle


def _finish(stepper: Stepper, grad_fn: Any, t_end: float, rec: _Recorder, writer: TrajectoryWriter | None,
            traj: Trajectory, min_angle: float) -> None:
    """The last row at t_end (a velocity solve for its stresslet unless sbdf2 recorded it), the
    final snapshot and the run's summary attributes. The checkpoint comes first, so that
    resuming a finished run rewrites the same last row instead of adding one."""
    if writer is not None:
        _write_checkpoint(writer, stepper, rec.next_snapshot)
    x, faces = stepper.state.vertices, stepper.state.faces
    if not (traj.rows and traj.rows[-1]["t"] >= t_end):
        rec.row(t_end, x, faces, stepper.evaluate(grad_fn, t_end))
    rec.snapshot(t_end, x, faces)
    if traj.final_vertices is None:   # a finished run resumed: no row was added, the final shape is the checkpoint's
        traj.final_vertices, traj.final_faces = np.array(x, dtype=float), np.asarray(faces)
    st = stepper.state
    summary = {"min_angle_deg": float(min_angle), "steps": int(st.steps), "rejected_steps": int(st.rejected),
               **{f"rejected_{cause}_steps": int(n) for cause, n in st.rejected_by.items()}}
    if stepper.settings.remesh:
        summary["futile_remeshes"] = int(st.futile_remeshes)
    traj.attrs.update(summary)
    if writer is not None:
        writer.write_final(x, faces if rec.variable_mesh else None)
        for k, v in summary.items():
            writer.h.attrs[k] = v
