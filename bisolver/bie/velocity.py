"""The velocity of a vesicle shape in a linear flow: the boundary-integral system at one shape.

``ShapeSystem`` holds what a solve at one shape needs (single and double layer, membrane
operators, bending traction), built once and reused by every solve at that shape (a rejected
step only refactorises); ``evaluate`` returns an ``Evaluation``: velocity, tension, traction
and the stresslet, for the far field u_inf = grad . (x - c) about the area centroid c.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..surface.ade import ADE, ade_energy_and_gradient, ade_traction, reduced_area_difference
from ..surface.curvature import vertex_area_weights
from ..surface.geometry import area_centroid, total_area
from ..surface.helfrich import bending_force_density, bending_force_from_fit
from .layer_potentials import QuadratureConfig, assemble_layers
from .membrane_operators import MembraneOperators, membrane_operators
from .membrane_solver import MembraneSolution, MembraneSolver, membrane_solver
from .stresslet import stresslet_tensor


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


class ShapeSystem:
    """The boundary-integral system of one shape (v, f) at viscosity ratio lam: S, K (lam != 1),
    the membrane operators and the bending traction (``bending_method`` "fit" or
    "variational"; ``fit_ridge`` stabilises the curvature fits; S stored as
    ``single_layer_dtype`` and K as ``double_layer_dtype``; ``mesh_motion``, how the vertices will move, sets the volume row;
    ``ade``: the area-difference traction is added to the bending traction, by the same method)."""

    def __init__(self, v: np.ndarray, f: np.ndarray, lam: float, quad: QuadratureConfig,
                 bending_method: str = "fit", fit_ridge: float = 0.0, single_layer_dtype: str = "float32",
                 mesh_motion: str = "material", ade: ADE | None = None, double_layer_dtype: str = "float32") -> None:
        self.v, self.f, self.lam = v, f, float(lam)
        self.S, self.K = assemble_layers(v, f, self.lam != 1.0, quad, np.dtype(single_layer_dtype).type,
                                         np.dtype(double_layer_dtype).type)
        self.ops = membrane_operators(v, f, fit_ridge=fit_ridge, volume_flux=mesh_motion)
        if bending_method == "fit":
            self.fb = bending_force_from_fit(self.ops.fit)   # the fit the membrane operators made
        else:
            self.fb = bending_force_density(v, f, method=bending_method)
        if ade is not None:
            self.fb = self.fb + self._ade_traction(bending_method, ade)
        self._solvers: dict[float, MembraneSolver] = {}
        self.last_solver: MembraneSolver | None = None

    def _ade_traction(self, bending_method: str, ade: ADE) -> np.ndarray:
        """[[f]]_ADE: from the fits' H, K and n, or the exact gradient of W_ADE per vertex area."""
        if bending_method == "fit":
            fit = self.ops.fit
            return ade_traction(fit.H, fit.K, fit.normals, reduced_area_difference(self.v, self.f),
                                total_area(self.v, self.f), ade)
        return ade_energy_and_gradient(self.v, self.f, ade)[1] / vertex_area_weights(self.v, self.f)[:, None]

    def solver(self, dt_implicit: float, deflate: bool = True, gmres_rtol: float = 1e-9,
               lagged: Any = None) -> MembraneSolver:
        """The solver for implicit step dt_implicit, kept for reuse (at most two: dt and 0)."""
        key = float(dt_implicit)
        if key not in self._solvers:
            self._solvers = {k: s for k, s in self._solvers.items() if k == 0.0}
            self._solvers[key] = membrane_solver(self.S, self.K, self.lam, self.ops, self.v, key, deflate, gmres_rtol,
                                                 lagged=lagged)
        self.last_solver = self._solvers[key]
        return self.last_solver

    def evaluate(self, grad: np.ndarray, dt_implicit: float = 0.0, deflate: bool = True,
                 gmres_rtol: float = 1e-9, lagged: Any = None, fb_extra: np.ndarray | None = None,
                 t_eval: float | None = None) -> Evaluation:
        """Velocity, tension and traction for u_inf = grad . (x - c), c the area centroid
        (``lagged``: a factorisation of an earlier shape to precondition with instead of
        refactorising; ``fb_extra`` (N, 3): a known traction added to the
        bending traction; ``t_eval``: the time of the solve, for the lagged solve's first guess)."""
        grad = np.asarray(grad, dtype=float)
        fb = self.fb if fb_extra is None else self.fb + fb_extra
        # about the area centroid: the uniform part grad . c only translates the force-free
        # vesicle, and left in, its round-off grows as exp(Ca / (pi De)) (docs/solver.md, "Frame")
        centre = area_centroid(self.v, self.ops.weights)
        sol = self.solver(dt_implicit, deflate, gmres_rtol, lagged).solve((self.v - centre) @ grad.T, fb, t_eval=t_eval)
        St = stresslet_tensor(self.v, self.ops.weights, sol.traction, sol.u, self.ops.normals, self.lam)
        return Evaluation(sol, self.ops, grad, St)
