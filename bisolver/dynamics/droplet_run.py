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

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..bie.droplet import DropletEvaluation, droplet_velocity
from ..bie.layer_potentials import QuadratureConfig
from ..bie.stresslet import stresslet_coefficient
from ..errors import SimulationError
from ..surface.geometry import area_volume_and_gradients, enclosed_volume, face_vectors, min_angle_deg
from ..surface.vesicle import Vesicle
from .mesh_motion import relax_tangential
from .stepper import as_grad_fn
from .trajectory import Trajectory


@dataclass(frozen=True)
class DropletSettings:
    """Step control of a drop run (see the module docstring)."""

    tol: float = 2e-4
    dt_initial: float = 0.01
    dt_max: float = 0.5
    relax_rate: float = 1.0
    min_angle_deg: float = 5.0          # a mesh sheared below this stops the run (SimulationError)
    quad: QuadratureConfig = QuadratureConfig()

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


def simulate_droplet(drop: Any, flow: Any, lam: float = 1.0, t_end: float = 1.0,
                     settings: DropletSettings | None = None, snapshot_every: float | None = None,
                     progress: bool = False) -> Trajectory:
    """Run the drop; returns a Trajectory (one row per accepted step, plus t_end)."""
    s = settings or DropletSettings()
    if not (np.isfinite(t_end) and t_end > 0):
        raise ValueError(f"t_end must be a positive number, got {t_end}")
    if not (np.isfinite(lam) and lam >= 0):
        raise ValueError(f"lam must be a finite number >= 0, got {lam}")
    grad_fn = as_grad_fn(flow)
    Ca = float(getattr(flow, "Ca", 1.0)) or 1.0
    ca_x = flow.Ca_x if hasattr(flow, "Ca_x") else (lambda t: float(grad_fn(t)[0, 0]))
    f = np.asarray(drop.faces, dtype=np.int64)
    x = np.array(drop.vertices, dtype=float)
    volume0 = enclosed_volume(x, f)
    traj = Trajectory.empty({"model": "droplet", "Ca": Ca, "De": float(getattr(flow, "De", 0.0)), "lam": float(lam),
                             "t_end": float(t_end), "tol": s.tol, "units": "lengths a, time mu_out a / gamma"}, f)
    evaluate = lambda y, t: droplet_velocity(y, f, grad_fn(t), lam, s.quad)    # noqa: E731

    def record(t: float, y: np.ndarray, ev: DropletEvaluation) -> None:
        traj.append(t, vertices=y, S=stresslet_coefficient(ev.S_tilde, Ca, enclosed_volume(y, f)), Ca_x=ca_x(t))

    t, dt = 0.0, s.dt_initial
    next_snap = 0.0 if snapshot_every else None
    traj.add_shape(0.0, x)
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=t_end, desc="droplet", unit="t", leave=False)
    ev0 = evaluate(x, t)
    record(t, x, ev0)
    try:
        while t < t_end - 1e-12:
            dt = min(dt, t_end - t, s.dt_max)
            un0 = ev0.normal_velocity
            x1 = x + dt * un0[:, None] * ev0.normals
            ev1 = evaluate(x1, t + dt)
            un1 = ev1.normal_velocity
            err = 0.5 * dt * float(np.max(np.abs(un1 - un0)))
            factor = 0.9 * np.sqrt(s.tol / max(err, 1e-300))
            if err > s.tol:
                dt *= max(0.2, factor)
                if dt < 1e-10:
                    raise SimulationError(t, dt, "the step fell below 1e-10 (the interface is unresolved)")
                continue
            step = 0.5 * dt * (un0[:, None] * ev0.normals + un1[:, None] * ev1.normals)
            xn = x + step
            E = 0.5 * (grad_fn(t) + grad_fn(t).T)
            xn = relax_tangential(xn, f, ev1.normals, min(0.5, s.relax_rate * dt * (1.0 + float(np.linalg.norm(E)))))
            xn = _project_volume(xn, f, volume0)
            if np.any(np.einsum("ij,ij->i", face_vectors(x, f), face_vectors(xn, f)) <= 0):
                dt *= 0.5
                continue
            x, t = xn, t + dt
            angle = min_angle_deg(x, f)
            if angle < s.min_angle_deg:
                raise SimulationError(t, dt, f"the mesh's smallest angle fell to {angle:.1f} deg "
                                             f"(below {s.min_angle_deg:g}): the drop outgrew its mesh")
            ev0 = evaluate(x, t)
            record(t, x, ev0)
            if next_snap is not None and t >= next_snap + snapshot_every - 1e-12:
                traj.add_shape(t, x)
                next_snap = t
            if bar is not None:
                bar.update(dt)
            dt *= min(2.0, factor)
    finally:
        if bar is not None:
            bar.close()
    if not traj.shape_t or traj.shape_t[-1] < t:
        traj.add_shape(t, x)
    return traj
