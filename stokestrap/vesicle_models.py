"""Vesicle models of a virtual experiment, from cheapest to fullest.

Each offers what the trap loop needs (``position_m``, ``advance(t_s, dt_s, flow, rng)``: the
centre advected by the realised flow with Brownian motion, as ``PointVesicle``) and, when it
has a shape, ``sync(t_s)`` to bring the shape up to time t_s under the velocity gradient the
device actually realised, plus ``true_D``, ``true_nu``, ``true_a_um`` and ``surface_um()``
(vertices in micrometres in the lab frame, faces) for the camera.

- ``tracer``: a point (no shape; D = 0 by convention, no surface).
- ``rigid``: a rigid sphere of radius a (D = 0, a spherical surface).
- ``quasi-spherical``: the l = 2 mode theory of bisolver (cheap, accurate for nu near 1); with
  the scene's ``effects.thermal`` its fluctuating version (``ThermalQuasiSphericalModel``).
- ``bi``: the full boundary-integral shape (bisolver.Stepper).
- ``droplet``: a clean drop on the same boundary-integral operators (bisolver.DropletStepper);
  its time unit tau_b_s is mu a / gamma.

Solver time is t_s / tau_b with tau_b = mu a^3 / kappa; the solver's velocity gradient is
grad_u (1/s) times tau_b.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from .constants import UM_PER_M
from .device.crossslot import FlowState
from .vesicle_point import PointVesicle


@dataclass
class GradientHistory:
    """Realised in-plane strain rate eps_x(t) (1/s) sampled by the loop since the last sync."""

    t_s: list[float] = field(default_factory=list)
    eps_per_s: list[float] = field(default_factory=list)

    def add(self, t_s: float, eps_x_per_s: float) -> None:
        self.t_s.append(float(t_s))
        self.eps_per_s.append(float(eps_x_per_s))

    def extend(self, t_s: np.ndarray, eps_x_per_s: np.ndarray) -> None:
        self.t_s.extend(np.asarray(t_s, float).tolist())
        self.eps_per_s.extend(np.asarray(eps_x_per_s, float).tolist())

    def gradient_function(self, tau_b_s: float) -> Callable[[float], np.ndarray]:
        """grad u in solver units as a function of solver time (piecewise constant samples)."""
        ts = np.asarray(self.t_s) / tau_b_s
        eps = np.asarray(self.eps_per_s) * tau_b_s

        def grad(tau: float) -> np.ndarray:
            i = int(np.clip(np.searchsorted(ts, tau, side="right") - 1, 0, len(ts) - 1))
            return np.diag([eps[i], -eps[i], 0.0])

        return grad

    def mean_eps_per_s(self) -> float:
        return float(np.mean(self.eps_per_s)) if self.eps_per_s else 0.0

    def clear(self) -> None:
        self.t_s.clear()
        self.eps_per_s.clear()


@dataclass
class TracerVesicle:
    """A point: the trap's cheapest vesicle (no shape)."""

    centre: PointVesicle
    has_shape = False

    @property
    def position_m(self) -> np.ndarray:
        return self.centre.position_m

    @position_m.setter
    def position_m(self, value: np.ndarray) -> None:
        self.centre.position_m = np.asarray(value, float)

    @property
    def radius_um(self) -> float:
        return self.centre.radius_um

    def advance(self, t_s: float, dt_s: float, flow: FlowState, rng: np.random.Generator) -> None:
        self.centre.advance(t_s, dt_s, flow, rng)

    def advance_many(self, t_s: float, dt_s: float, eps_x_per_s: np.ndarray, translation_m_per_s: np.ndarray,
                     rng: np.random.Generator) -> np.ndarray:
        """n fine steps of the centre at once (PointVesicle.advance_many); positions (n, 2) in m."""
        return self.centre.advance_many(t_s, dt_s, eps_x_per_s, translation_m_per_s, rng)

    def sync(self, t_s: float) -> None:
        """A point has no shape to bring up to date."""

    true_D = 0.0
    true_nu = 1.0

    @property
    def true_a_um(self) -> float:
        return self.centre.radius_um


@dataclass
class ShapedVesicle(TracerVesicle):
    """Base of the models with a shape: the centre as a tracer, the shape advanced lazily."""

    tau_b_s: float = 1.0
    z_um: float = 0.0
    history: GradientHistory = field(default_factory=GradientHistory)
    t_shape_s: float = 0.0
    has_shape = True

    def advance(self, t_s: float, dt_s: float, flow: FlowState, rng: np.random.Generator) -> None:
        self.centre.advance(t_s, dt_s, flow, rng)
        self.history.add(t_s, flow.eps_x_per_s)

    def advance_many(self, t_s, dt_s, eps_x_per_s, translation_m_per_s, rng) -> np.ndarray:
        self.history.extend(t_s + dt_s * np.arange(len(eps_x_per_s)), eps_x_per_s)
        return self.centre.advance_many(t_s, dt_s, eps_x_per_s, translation_m_per_s, rng)

    def sync(self, t_s: float) -> None:
        """Advance the shape from the last sync to t_s under the recorded realised gradient."""
        if t_s <= self.t_shape_s or not self.history.t_s:
            return
        grad = self.history.gradient_function(self.tau_b_s)
        self._advance_shape(grad, self.t_shape_s / self.tau_b_s, t_s / self.tau_b_s)
        self.t_shape_s = t_s
        self.history.clear()

    def _advance_shape(self, grad: Callable[[float], np.ndarray], tau0: float, tau1: float) -> None:
        raise NotImplementedError  # every concrete model defines its shape dynamics

    def unit_surface(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (units of a, centred) and faces of the current shape."""
        raise NotImplementedError

    def surface_um(self) -> tuple[np.ndarray, np.ndarray]:
        """Vertices in micrometres, lab frame (centre at position_m, z offset z_um), and faces."""
        v, f = self.unit_surface()
        c = np.array([self.position_m[0] * UM_PER_M, self.position_m[1] * UM_PER_M, self.z_um])
        return v * self.radius_um + c, f

    @property
    def true_D(self) -> float:  # type: ignore[override]
        """D = (lx - ly)/(lx + ly) of the smooth surface the mesh samples (bisolver.Vesicle.deformation:
        extents from local quadratic fits at the extreme vertices, not the vertices' bounding box)."""
        import bisolver
        return float(bisolver.Vesicle(*self.unit_surface()).deformation())

    @property
    def true_nu(self) -> float:  # type: ignore[override]
        """Reduced volume of the current surface mesh."""
        import bisolver
        return bisolver.Vesicle(*self.unit_surface()).reduced_volume

    @property
    def true_a_um(self) -> float:  # type: ignore[override]
        """Equivalent radius sqrt(A / 4 pi) of the current surface, um."""
        import bisolver
        return self.radius_um * float(np.sqrt(bisolver.Vesicle(*self.unit_surface()).area / (4 * np.pi)))


@dataclass
class RigidSphereVesicle(ShapedVesicle):
    """A rigid sphere: no deformation, a spherical surface for the camera."""

    level: int = 3

    def _advance_shape(self, grad, tau0, tau1) -> None:
        return None   # a rigid sphere does not deform

    def unit_surface(self):
        import bisolver
        return bisolver.icosphere(self.level)

    @property
    def true_D(self) -> float:  # type: ignore[override]
        return 0.0


@dataclass
class DeformableVesicle(ShapedVesicle):
    """A shape with reduced volume nu, viscosity ratio lam, initial shape and mesh level."""

    nu: float = 0.9
    lam: float = 1.0
    shape: str = "prolate"
    level: int = 3


@dataclass
class QuasiSphericalModel(DeformableVesicle):
    """The quasi-spherical l = 2 theory (bisolver.QuasiSphericalVesicle) as the shape."""

    model: Any = None

    def __post_init__(self) -> None:
        import bisolver
        self.model = bisolver.QuasiSphericalVesicle(nu=self.nu, lam=self.lam, shape=self.shape)

    def _advance_shape(self, grad, tau0, tau1) -> None:
        self.model.advance(grad, tau0, tau1, rtol=1e-6)

    def unit_surface(self):
        import bisolver
        v, f = self.model.surface(self.level)
        # scaled to area 4 pi so that the scene's radius stays the equivalent radius; at finite
        # amplitude the surface 1 + n.Q.n has a reduced volume below the theory's nu (true_nu
        # reports the mesh's own)
        return v * np.sqrt(4 * np.pi / bisolver.Vesicle(v, f).area), f


@dataclass
class ThermalQuasiSphericalModel(DeformableVesicle):
    """The quasi-spherical vesicle with thermal shape fluctuations (bisolver.FluctuatingVesicle):
    the mean l = 2 shape follows the flow at the tension that keeps the excess area, and the
    modes l = 2..l_max fluctuate about it. Starts at thermal equilibrium at rest (mean sphere);
    kT is k_B T / kappa; the solver's R (volume radius) stands for a (they differ at O(Delta))."""

    kT: float = 1.0 / 22.3
    seed: int | None = None
    model: Any = None

    def __post_init__(self) -> None:
        import bisolver
        self.model = bisolver.FluctuatingVesicle(nu=self.nu, kT=self.kT, lam=self.lam, seed=self.seed)

    def _advance_shape(self, grad, tau0, tau1) -> None:
        self.model.advance(grad, tau0, tau1)

    def unit_surface(self):
        return self.model.surface()


@dataclass
class BoundaryIntegralModel(DeformableVesicle):
    """The full boundary-integral shape: bisolver.Stepper under the realised gradient.

    The solver takes its own accuracy-controlled steps (not one per control period): a step
    [t_n, t_n + dt] is taken once the loop has realised the gradient over all of it, and in
    between the shape is extrapolated linearly from the last two solver states (error O(dt^2),
    within the step tolerance; not across a remesh, which changes the vertices).
    ``last_stresslet_per_volume`` is S~/V of the last solver state. ``strong_flow``: the solver
    runs ``bisolver.SolverSettings.strong_flow(tol=tol)`` (remeshed) from the next level's
    equilibrium sampled on this level's mesh, as ``bisolver run --strong-flow`` does.
    """

    tol: float = 2e-4               # solver step tolerance (bisolver.SolverSettings.tol)
    strong_flow: bool = False
    stepper: Any = None
    last_stresslet_per_volume: np.ndarray | None = None
    _tau_now: float = 0.0
    _prev: tuple[float, np.ndarray, int] | None = None   # (t, vertices, remeshes so far) before the last step

    def __post_init__(self) -> None:
        import bisolver
        finer = self.level + 1 if self.strong_flow and self.level < 5 and self.nu < 1.0 else None
        v = bisolver.make_vesicle(nu=self.nu, level=self.level, shape=self.shape, relax=True, relax_level=finer)
        settings = (bisolver.SolverSettings.strong_flow(tol=self.tol) if self.strong_flow
                    else bisolver.SolverSettings(tol=self.tol))
        self.stepper = bisolver.Stepper(v, lam=self.lam, settings=settings)

    def sync(self, t_s: float) -> None:
        """Take every solver step that the realised gradient up to t_s fully covers."""
        tau = t_s / self.tau_b_s
        self._tau_now = max(self._tau_now, tau)
        if not self.history.t_s:
            return
        grad = self.history.gradient_function(self.tau_b_s)
        st = self.stepper.state
        while st.t + st.dt_next <= tau:
            prev = (st.t, np.array(st.vertices), len(self.stepper.remesh_events))
            self.stepper.step(grad, st.t + st.dt_next)
            st = self.stepper.state
            self._prev = prev
            if st.stresslet_per_volume is not None:
                self.last_stresslet_per_volume = st.stresslet_per_volume
        # keep the realised gradient from the solver's time on (the next step needs it)
        keep = np.asarray(self.history.t_s) >= st.t * self.tau_b_s - 1e-12
        if not keep.all():
            first = int(np.argmax(keep)) - 1 if keep.any() else len(keep) - 1
            first = max(first, 0)
            del self.history.t_s[:first]
            del self.history.eps_per_s[:first]
        self.t_shape_s = t_s

    def unit_surface(self):
        st = self.stepper.state
        v = st.vertices
        if self._prev is not None and self._tau_now > st.t and self._prev[2] == len(self.stepper.remesh_events):
            t0, v0, _ = self._prev
            v = v + (self._tau_now - st.t) / (st.t - t0) * (v - v0)
        return np.asarray(v), np.asarray(self.stepper.faces)


@dataclass
class DropletModel(ShapedVesicle):
    """A clean drop (bisolver.DropletStepper, drop units) under the realised gradient; its shape
    advances to each sync time exactly (its steps stop there). tau_b_s is mu a / gamma."""

    lam: float = 1.0
    level: int = 3
    tol: float = 2e-4               # drop step tolerance (bisolver.DropletSettings.tol, units of a)
    stepper: Any = None

    def __post_init__(self) -> None:
        import bisolver
        self.stepper = bisolver.DropletStepper(bisolver.make_droplet(self.level), lam=self.lam,
                                               settings=bisolver.DropletSettings(tol=self.tol))

    def _advance_shape(self, grad, tau0, tau1) -> None:
        while self.stepper.t < tau1 - 1e-12:
            self.stepper.step(grad, tau1)

    def unit_surface(self):
        return np.asarray(self.stepper.vertices), np.asarray(self.stepper.faces)
