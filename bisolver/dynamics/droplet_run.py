"""A clean drop in a linear flow from t = 0 to t_end (drop units: lengths by a, time by mu_out a /
gamma, Ca the drop capillary number), as a ``Trajectory``.

Each step is Heun's (explicit trapezoid) on the normal velocity of ``bie.droplet``, x' = (u.n) n,
with the Euler-Heun difference dt/2 max |u1.n1 - u0.n0| as the local error held below ``tol``
(units of a; the step grows at most 2x, shrinks to at most 0.2x, safety 0.9); then a tangential
relaxation of the mesh (a fraction ``relax_rate`` dt (1 + |E|) of the way to the neighbours'
mean, at most 1/2) and a Newton projection onto the initial volume. The interface is
capillary-stiff, so the stable step scales with the mesh size: explicit steps suit drops
near breakup less than a semi-implicit scheme would (left for later; docs/droplets.md).
Rows hold D, extents, area, volume and the stresslet coefficient S = S~ / (Ca V).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..bie.droplet import DropletEvaluation, droplet_velocity
from ..bie.layer_potentials import QuadratureConfig
from ..bie.stresslet import stresslet_coefficient
from ..errors import SimulationError
from ..surface.droplet import Droplet
from ..surface.geometry import area_volume_and_gradients, enclosed_volume, face_vectors, min_angle_deg
from ..surface.remesh import RemeshSettings, mean_edge_length, remesh
from .mesh_motion import relax_tangential
from .remeshing import RemeshEvent, off_size_field
from .stepper import as_grad_fn
from .trajectory import Trajectory


# A drop's size field: edges at most 0.15 x the smallest local radius of curvature (the vesicle
# default, 0.35, leaves a level-3 drop unrefined up to breakup; docs/droplets.md, "Breakup").
DROPLET_REMESH = RemeshSettings(curvature_fraction=0.15)


@dataclass(frozen=True)
class DropletSettings:
    """Step control of a drop run (see the module docstring)."""

    tol: float = 2e-4
    dt_initial: float = 0.01
    dt_max: float = 0.5
    relax_rate: float = 1.0
    min_angle_deg: float = 5.0          # a mesh sheared below this stops the run (SimulationError)
    quad: QuadratureConfig = QuadratureConfig()
    remesh: RemeshSettings | None = None   # the mesh follows the shape (``_remesh_if_needed``); None: fixed

    def __post_init__(self) -> None:
        for name in ("tol", "dt_initial", "dt_max"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a number > 0, got {value!r}")


def _project_volume(x: np.ndarray, f: np.ndarray, volume0: float, iters: int = 3) -> np.ndarray:
    for _ in range(iters):
        _, vol, _, gV = area_volume_and_gradients(x, f)
        x = x + ((volume0 - vol) / np.sum(gV * gV)) * gV
    return x


class DropletStepper:
    """A drop's state (t, vertices) advanced by accepted Heun steps; the next step's size in ``dt``."""

    def __init__(self, drop: Any, lam: float = 1.0, settings: DropletSettings | None = None, t0: float = 0.0) -> None:
        if not (np.isfinite(lam) and lam >= 0):
            raise ValueError(f"lam must be a finite number >= 0, got {lam}")
        self.s = settings or DropletSettings()
        self.lam = float(lam)
        self.faces = np.asarray(drop.faces, dtype=np.int64)
        self.vertices = np.array(drop.vertices, dtype=float)
        self.volume0 = enclosed_volume(self.vertices, self.faces)
        self.t, self.dt = float(t0), self.s.dt_initial
        self._ev: tuple[float, DropletEvaluation] | None = None
        self.max_edge = mean_edge_length(self.vertices, self.faces)   # the remesher's largest target edge
        self.steps, self.since_remesh = 0, 0
        self.remesh_events: list[RemeshEvent] = []

    def evaluate(self, grad_fn: Any, t: float | None = None) -> DropletEvaluation:
        """The velocity at the current shape (cached for the current time)."""
        t = self.t if t is None else t
        if self._ev is None or self._ev[0] != t:
            self._ev = (t, droplet_velocity(self.vertices, self.faces, grad_fn(t), self.lam, self.s.quad))
        return self._ev[1]

    def step(self, grad_fn: Any, t_max: float) -> float:
        """One accepted step, ending at or before t_max; returns its size."""
        s, f, x = self.s, self.faces, self.vertices
        ev0 = self.evaluate(grad_fn)
        while True:
            dt = min(self.dt, t_max - self.t, s.dt_max)
            un0 = ev0.normal_velocity
            ev1 = droplet_velocity(x + dt * un0[:, None] * ev0.normals, f, grad_fn(self.t + dt), self.lam, s.quad)
            un1 = ev1.normal_velocity
            err = 0.5 * dt * float(np.max(np.abs(un1 - un0)))
            factor = 0.9 * np.sqrt(s.tol / max(err, 1e-300))
            if err > s.tol:
                self.dt = dt * max(0.2, factor)
                if self.dt < 1e-10:
                    raise SimulationError(self.t, dt, "the step fell below 1e-10 (the interface is unresolved)")
                continue
            xn = x + 0.5 * dt * (un0[:, None] * ev0.normals + un1[:, None] * ev1.normals)
            L = grad_fn(self.t)
            E = 0.5 * (L + L.T)
            xn = relax_tangential(xn, f, ev1.normals, min(0.5, s.relax_rate * dt * (1.0 + float(np.linalg.norm(E)))))
            xn = _project_volume(xn, f, self.volume0)
            if np.any(np.einsum("ij,ij->i", face_vectors(x, f), face_vectors(xn, f)) <= 0):
                self.dt = 0.5 * dt
                continue
            break
        self.vertices, self.t = xn, self.t + dt
        self.steps += 1
        angle = min_angle_deg(xn, f)
        if s.remesh is not None and self._remesh_if_needed(angle):
            angle = min_angle_deg(self.vertices, self.faces)
        if angle < s.min_angle_deg:
            raise SimulationError(self.t, dt, f"the mesh's smallest angle fell to {angle:.1f} deg "
                                              f"(below {s.min_angle_deg:g}): the drop outgrew its mesh")
        self.dt = dt * min(2.0, factor)
        return dt


    def _remesh_if_needed(self, angle: float) -> bool:
        """Remesh (``surface.remesh``) when the smallest angle falls below the trigger, or, every
        check_every steps, when the edges stray from the curvature size field; the volume is
        restored. A drop's Heun step carries no history, so nothing else is transferred."""
        o = self.s.remesh
        self.since_remesh += 1
        if self.since_remesh < o.check_every and angle >= o.floor_min_angle_deg:
            return False
        if angle >= o.trigger_min_angle_deg and (self.steps % o.check_every
                                                 or not off_size_field(self.vertices, self.faces, o, self.max_edge)):
            return False
        t0 = time.perf_counter()
        res = remesh(self.vertices, self.faces, o, max_edge=self.max_edge, t=self.t)
        dV = enclosed_volume(res.vertices, res.faces) / self.volume0 - 1.0
        x = _project_volume(res.vertices, res.faces, self.volume0)
        # area_correction 0: a drop's area is free, only its volume is restored
        self.remesh_events.append(RemeshEvent(self.t, len(self.vertices), len(x), res.min_angle_before_deg,
                                              min_angle_deg(x, res.faces), 0.0, float(dV), res.splits,
                                              res.collapses, res.flips, time.perf_counter() - t0, int(res.capped)))
        self.vertices, self.faces, self._ev, self.since_remesh = x, np.asarray(res.faces, dtype=np.int64), None, 0
        return True


def simulate_droplet(drop: Any, flow: Any, lam: float = 1.0, t_end: float = 1.0,
                     settings: DropletSettings | None = None, snapshot_every: float | None = None,
                     progress: bool = False) -> Trajectory:
    """Run the drop; returns a Trajectory (one row per accepted step, plus t_end)."""
    if not (np.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be a positive number, got {t_end}")
    stepper = DropletStepper(drop, lam, settings)
    s, f = stepper.s, stepper.faces
    grad_fn = as_grad_fn(flow)
    Ca = float(getattr(flow, "Ca", 1.0)) or 1.0
    ca_x = flow.Ca_x if hasattr(flow, "Ca_x") else (lambda t: float(grad_fn(t)[0, 0]))
    traj = Trajectory.empty({"model": "droplet", "Ca": Ca, "De": float(getattr(flow, "De", 0.0)), "lam": float(lam),
                             "t_end": float(t_end), "tol": s.tol, "units": "lengths a, time mu_out a / gamma"}, f)

    def record() -> None:
        ev, y, g = stepper.evaluate(grad_fn), stepper.vertices, stepper.faces
        S = stresslet_coefficient(ev.S_tilde, Ca, enclosed_volume(y, g))
        if g is f:
            traj.append(stepper.t, vertices=y, S=S, Ca_x=ca_x(stepper.t))
        else:   # remeshed
            traj.append(stepper.t, vesicle=Droplet(y, g), S=S, Ca_x=ca_x(stepper.t))

    def snapshot() -> None:
        traj.add_shape(stepper.t, stepper.vertices, None if stepper.faces is f else stepper.faces)

    last_snap = 0.0
    traj.add_shape(0.0, stepper.vertices)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=t_end, desc="droplet", unit="t", leave=False)
    record()
    try:
        while stepper.t < t_end - 1e-12:
            n_remeshes = len(stepper.remesh_events)
            dt = stepper.step(grad_fn, t_end)
            record()
            for event in stepper.remesh_events[n_remeshes:]:
                traj.add_remesh(asdict(event))
            if snapshot_every and stepper.t >= last_snap + snapshot_every - 1e-12:
                snapshot()
                last_snap = stepper.t
            if bar is not None:
                bar.update(dt)
    finally:
        if bar is not None:
            bar.close()
    if traj.shape_t[-1] < stepper.t:
        snapshot()
    return traj
