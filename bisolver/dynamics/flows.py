"""Imposed linear flows u_inf(x, t) = grad_u(t) . x (non-dimensional: velocity by kappa/(mu a^2)).

``LAOE`` is the paper's Eq. grad_U_LAOE_non_dim: grad_u = Ca diag(-sin 2 pi De t, sin 2 pi De t, 0),
so x is compressional in the first half cycle. ``Ca`` is the nominal amplitude used to
normalise the stresslet (S = S~ / (Ca V)); ``Ca_x(t)`` is the instantaneous x strain rate
(the paper's Eq. cax for LAOE). The solver applies the flow about the vesicle's centroid c,
u_inf = grad_u . (x - c): the vesicle sits at the stagnation point, as the Stokes trap holds it
(the uniform part grad_u . c would only translate it; docs/solver.md, "Frame").
"""
from __future__ import annotations

from typing import Callable

import numpy as np


def _check_finite_positive(name: str, value: float, allow_zero: bool = False) -> float:
    value = float(value)
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        rng = "[0, inf)" if allow_zero else "(0, inf)"
        raise ValueError(f"{name} must be a finite number in {rng}, got {value}")
    return value


class LinearFlow:
    """Any linear flow given by a function t -> grad_u (3, 3); u_inf = grad_u . x.

    The gradient must be traceless (incompressible); ``Ca`` normalises the stresslet.
    Subclasses override ``grad`` (and ``Ca_x`` when it has a closed form).
    """

    def __init__(self, grad_fn: Callable[[float], np.ndarray], Ca: float = 1.0) -> None:
        if not callable(grad_fn):
            raise TypeError("grad_fn must be a callable t -> (3, 3) velocity gradient")
        self.grad_fn = grad_fn
        self.Ca = _check_finite_positive("Ca", Ca)

    @classmethod
    def from_function(cls, fn: Callable[[float], np.ndarray], Ca: float = 1.0) -> "LinearFlow":
        """Wrap ``fn(t) -> (3, 3)``, e.g. the strain rate the trap's regulators realise."""
        return LinearFlow(fn, Ca)

    def grad(self, t: float) -> np.ndarray:
        """Velocity gradient L_ij = d u_i / d x_j at time t, (3, 3)."""
        g = np.asarray(self.grad_fn(float(t)), dtype=float)
        if g.shape != (3, 3):
            raise ValueError(f"grad_u(t) must have shape (3, 3), got {g.shape}")
        tr = np.trace(g)
        if abs(tr) > 1e-9 * max(1.0, np.abs(g).max()):
            raise ValueError(f"grad_u(t) must be traceless (incompressible); trace = {tr:.3g} at t = {t}")
        return g

    def velocity(self, x: np.ndarray, t: float) -> np.ndarray:
        """u_inf(x, t) = grad_u(t) . x for points x (N, 3)."""
        return np.asarray(x) @ self.grad(t).T

    def Ca_x(self, t: float) -> float:
        """Instantaneous x strain rate grad_u[0, 0](t)."""
        return float(self.grad(t)[0, 0])

    @property
    def period(self) -> float | None:
        """Period of the flow (None for a non-periodic flow)."""
        return None

    def describe(self) -> dict:
        """Attributes recorded with a trajectory."""
        return {"flow": type(self).__name__, "Ca": self.Ca, "De": 0.0}

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v}" for k, v in self.describe().items() if k != "flow")
        return f"{type(self).__name__}({args})"


class LAOE(LinearFlow):
    """Large amplitude oscillatory extension: grad_u = Ca diag(-sin 2 pi De t, sin 2 pi De t, 0)."""

    def __init__(self, Ca: float, De: float) -> None:
        self.Ca = _check_finite_positive("Ca", Ca)
        self.De = _check_finite_positive("De", De)
        self.grad_fn = self.grad

    def grad(self, t: float) -> np.ndarray:
        s = np.sin(2.0 * np.pi * self.De * float(t))
        return self.Ca * np.diag([-s, s, 0.0])

    def Ca_x(self, t: float) -> float:
        """-Ca sin(2 pi De t) (paper's Eq. cax)."""
        return float(-self.Ca * np.sin(2.0 * np.pi * self.De * t))

    @property
    def period(self) -> float:
        return 1.0 / self.De

    def describe(self) -> dict:
        return {"flow": "LAOE", "Ca": self.Ca, "De": self.De}


class PlanarExtension(LinearFlow):
    """Steady planar extension: grad_u = Ca diag(1, -1, 0) (x extensional)."""

    def __init__(self, Ca: float) -> None:
        self.Ca = _check_finite_positive("Ca", Ca)
        self.grad_fn = self.grad

    def grad(self, t: float) -> np.ndarray:
        return self.Ca * np.diag([1.0, -1.0, 0.0])

    def Ca_x(self, t: float) -> float:
        return float(self.Ca)


class NoFlow(LinearFlow):
    """Quiescent fluid (relaxation runs); the stresslet is normalised with Ca = 1."""

    def __init__(self) -> None:
        self.Ca = 1.0
        self.grad_fn = self.grad

    def grad(self, t: float) -> np.ndarray:
        return np.zeros((3, 3))

    def Ca_x(self, t: float) -> float:
        return 0.0

    def describe(self) -> dict:
        return {"flow": "NoFlow", "Ca": 0.0, "De": 0.0}
