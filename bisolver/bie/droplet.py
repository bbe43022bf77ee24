"""The velocity of a clean drop in a linear flow: constant interfacial tension, viscosity ratio lam.

Units of a drop: lengths by its radius a, velocities by gamma / mu_out, time by mu_out a / gamma,
traction by gamma / a; the flow gradient is the capillary number times the unit gradient,
Ca_d = mu_out eps0 a / gamma. The traction jump is Young-Laplace's, [[f]] = 2 H n (H = 1 on the
unit sphere, n outward), and the interface velocity solves the second-kind equation of the
vesicle solve without the membrane (Rallison & Acrivos 1978; Pozrikidis 1992):

    (1 + lam)/2 u - (1 - lam) K u = u_inf - S [[f]],

directly at lam = 1, by GMRES on the Wielandt-deflated double layer otherwise. The stresslet is
the vesicle's formula with this traction (bie.stresslet).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..surface.curvature import fitted_curvature
from ..surface.geometry import area_centroid, vertex_areas
from .dense import dense_matvec
from .layer_potentials import DeflatedDoubleLayer, QuadratureConfig, assemble_layers
from .stresslet import stresslet_tensor


@dataclass
class DropletEvaluation:
    """Interface velocity (N, 3), traction jump (N, 3), outward normals, vertex areas, the
    stresslet S~ (3, 3) and the GMRES iterations (0 at lam = 1)."""

    u: np.ndarray
    traction: np.ndarray
    normals: np.ndarray
    weights: np.ndarray
    S_tilde: np.ndarray
    iterations: int

    @property
    def normal_velocity(self) -> np.ndarray:
        return np.einsum("ij,ij->i", self.u, self.normals)


def droplet_velocity(v: np.ndarray, f: np.ndarray, grad: np.ndarray, lam: float = 1.0,
                     quad: QuadratureConfig | None = None, gmres_rtol: float = 1e-10) -> DropletEvaluation:
    """u on the interface for u_inf = grad . (x - c), c the area centroid (drop units)."""
    if not (np.isfinite(lam) and lam >= 0):
        raise ValueError(f"lam must be a finite number >= 0, got {lam}")
    fit = fitted_curvature(v, f)
    n = fit.normals
    traction = 2.0 * fit.H[:, None] * n
    S, K = assemble_layers(v, f, lam != 1.0, quad or QuadratureConfig())
    w = vertex_areas(v, f)
    u_inf = (v - area_centroid(v, w)) @ np.asarray(grad, float).T
    rhs = u_inf.reshape(-1) - dense_matvec(S, traction.reshape(-1))
    its = 0
    if lam == 1.0:
        u = rhs
    else:
        u, its = DeflatedDoubleLayer(K, lam, v, f).solve(rhs, rtol=gmres_rtol)
    u = u.reshape(-1, 3)
    return DropletEvaluation(u=u, traction=traction, normals=n, weights=w,
                             S_tilde=stresslet_tensor(v, w, traction, u, n, lam), iterations=its)
