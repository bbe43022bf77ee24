"""Point vesicle: the centre of a sphere of radius a advected by the local linear flow, with
Brownian motion (Stokes-Einstein D = k_B T / (6 pi mu a)).

For a linear flow the Faxen correction vanishes, so the centre moves with the undisturbed
velocity. Over a step dt with frozen grad u = diag(g_x, g_y) and translation U each axis is an
Ornstein-Uhlenbeck process integrated exactly:

    x_i <- e^{g_i dt} x_i + U_i (e^{g_i dt} - 1)/g_i + sqrt(D (e^{2 g_i dt} - 1)/g_i) xi.

Any vesicle-centre model offers ``position_m`` (2,) and ``advance(t_s, dt_s, flow, rng)``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from .constants import KT_J, M_PER_UM, MU_OUT_PA_S
from .device.crossslot import FlowState


class VesicleCentreModel(Protocol):
    """What the trap loop needs from a vesicle model (rigid, quasi-spherical, BI ...)."""

    position_m: np.ndarray

    def advance(self, t_s: float, dt_s: float, flow: FlowState, rng: np.random.Generator) -> None: ...


def _phi(z: np.ndarray) -> np.ndarray:
    """(e^z - 1)/z, stable near 0."""
    z = np.asarray(z, dtype=float)
    out = np.ones_like(z)
    big = np.abs(z) > 1e-8
    out[big] = np.expm1(z[big]) / z[big]
    out[~big] = 1.0 + 0.5 * z[~big]
    return out


@dataclass
class PointVesicle:
    """Tracer sphere of radius_um (um) in a liquid of viscosity_pa_s at temperature kT_j.

    brownian=False gives pure advection; position_m is the in-plane centre (x, y) in m.
    """

    radius_um: float = 10.0
    viscosity_pa_s: float = MU_OUT_PA_S
    kT_j: float = KT_J
    brownian: bool = True
    position_m: np.ndarray = field(default_factory=lambda: np.zeros(2))

    def __post_init__(self) -> None:
        if not 0.1 <= self.radius_um <= 1000.0:
            raise ValueError(f"radius_um: must be in [0.1, 1000] um, got {self.radius_um}")
        if not self.viscosity_pa_s > 0:
            raise ValueError(f"viscosity_pa_s: must be > 0 Pa s, got {self.viscosity_pa_s}")
        if not self.kT_j > 0:
            raise ValueError(f"kT_j: must be > 0 J, got {self.kT_j}")
        self.position_m = np.asarray(self.position_m, dtype=float).reshape(2).copy()

    @property
    def diffusivity_m2_per_s(self) -> float:
        """Stokes-Einstein D = kT / (6 pi mu a) in m^2/s."""
        return self.kT_j / (6.0 * np.pi * self.viscosity_pa_s * self.radius_um * M_PER_UM)

    def advance(self, t_s: float, dt_s: float, flow: FlowState, rng: np.random.Generator) -> None:
        g = np.array([flow.eps_x_per_s, -flow.eps_x_per_s])
        z = g * dt_s
        e = np.exp(z)
        phi = _phi(z)
        x = e * self.position_m + flow.translation_m_per_s * phi * dt_s
        if self.brownian:
            var = self.diffusivity_m2_per_s * dt_s * 2.0 * _phi(2.0 * z)
            x = x + np.sqrt(var) * rng.standard_normal(2)
        self.position_m = x

    def advance_many(self, t_s: float, dt_s: float, eps_x_per_s: np.ndarray, translation_m_per_s: np.ndarray,
                     rng: np.random.Generator) -> np.ndarray:
        """n fine steps at once (the same recurrence as n calls of advance); returns the
        position (n, 2) in m at the start of each step. eps_x_per_s (n,), translation (n, 2)."""
        eps = np.asarray(eps_x_per_s, dtype=float)
        g = np.stack([eps, -eps], axis=1) * dt_s                          # (n, 2)
        e = np.exp(g)
        b = np.asarray(translation_m_per_s, dtype=float) * _phi(g) * dt_s
        if self.brownian:
            b = b + np.sqrt(self.diffusivity_m2_per_s * dt_s * 2.0 * _phi(2.0 * g)) * rng.standard_normal(g.shape)
        # x_{i+1} = e_i x_i + b_i  =>  x_i = c_i (x_0 + sum_{m<i} b_m / c_{m+1}),  c_i = prod_{m<i} e_m
        c = np.vstack([np.ones((1, 2)), np.cumprod(e, axis=0)])           # (n+1, 2)
        acc = np.vstack([np.zeros((1, 2)), np.cumsum(b / c[1:], axis=0)])
        x = c * (self.position_m[None, :] + acc)                          # (n+1, 2)
        self.position_m = x[-1].copy()
        return x[:-1]
