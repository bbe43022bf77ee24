"""A quasi-spherical vesicle with thermal shape fluctuations under a linear flow.

The shape is r(n) = 1 + n.Q.n + sum_{l=2..l_max} u_lm Y_lm(n) (lengths by R, time by
mu_out R^3 / kappa, kT in units of kappa). Q, the mean l = 2 shape, follows the flow as in the
quasi-spherical theory (analysis.quasispherical) with the tension as a field that keeps the
mean excess area:

    dQ/dt = W.Q - Q.W + (60 E - 24 (6 + sigma_bar) Q) / (32 + 23 lambda),
    (16 pi / 15) |Q|^2 + kT sum_{l=2..l_cut} (2l + 1) / (2 (l (l + 1) + sigma_bar)) = Delta(nu),

and the u_lm fluctuate about it (analysis.thermal.ThermalModes) at that tension. At rest Q
relaxes to 0 and the whole excess area is in the fluctuations; in strong flow Q takes the
area, the tension rises and the fluctuations are squeezed out. As kT -> 0 this is the
deterministic model (|Q| constant). Gaussian theory: valid while Delta kappa / k_B T is small
enough that no mode's amplitude is of order one (nu >~ 0.99 at kappa = 22 k_B T).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.optimize import brentq

from ..surface.spherical_grid import SphericalGrid
from .quasispherical import excess_area
from .thermal import L_CUT_DEFAULT, SIGMA_MIN, ThermalModes, tension_from_excess_area

AREA_PER_Q2 = 16.0 * np.pi / 15.0     # excess area of r = 1 + n.Q.n per |Q|^2 (Frobenius)
_LOG_S = np.linspace(-30.0, 25.0, 3000)   # log(sigma_bar + 6) of the tension table
STEP_STRAIN = 0.01                        # implicit Euler steps of at most this strain


@dataclass
class FluctuatingVesicle:
    """Mean l = 2 shape in flow plus thermal modes l = 2..l_max (see the module docstring)."""

    nu: float
    kT: float
    lam: float = 1.0
    l_max: int = 24
    l_cut: int = L_CUT_DEFAULT
    n_theta: int = 96
    n_phi: int = 128
    seed: int | None = None
    Q: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        if not 0.0 < self.nu < 1.0:
            raise ValueError(f"nu: must be in (0, 1) for a fluctuating quasi-spherical vesicle, got {self.nu}")
        if not self.kT > 0:
            raise ValueError(f"kT: must be > 0 (k_B T / kappa), got {self.kT}")
        self.delta = excess_area(self.nu)
        self.grid = SphericalGrid(l_max=self.l_max, n_theta=self.n_theta, n_phi=self.n_phi)
        l = np.arange(2, self.l_cut + 1, dtype=float)
        s = SIGMA_MIN + np.exp(_LOG_S)
        area = self.kT * ((2 * l + 1)[None, :] / (2 * (l * (l + 1))[None, :] + 2 * s[:, None])).sum(axis=1)
        self._log_area = np.log(area[::-1])          # increasing, for np.interp
        self._log_s = _LOG_S[::-1]
        sigma0 = tension_from_excess_area(self.delta - AREA_PER_Q2 * float(np.sum(self.Q ** 2)), self.kT, self.l_cut)
        self.modes = ThermalModes(self.grid.l, sigma0, self.kT, self.lam, rng=np.random.default_rng(self.seed))

    @property
    def sigma_bar(self) -> float:
        return self.modes.sigma_bar

    def tension(self, Q: np.ndarray) -> float:
        """sigma_bar at which the thermal modes store the excess area that Q leaves (log-log table)."""
        return self._tension_of_norm(float(np.linalg.norm(Q)))

    def _tension_of_norm(self, q: float) -> float:
        rem = self.delta - AREA_PER_Q2 * q * q
        la = np.log(max(rem, np.exp(self._log_area[0])))
        return float(SIGMA_MIN + np.exp(np.interp(la, self._log_area, self._log_s)))

    def _implicit_step(self, Q: np.ndarray, grad_u: np.ndarray, h: float) -> np.ndarray:
        """Q + h (W.Q - Q.W + 60 E / Z) = (1 + h gamma(|Q_new|)) Q_new, gamma = 24 (6 + sigma_bar) / Z:
        the restoring term implicit (it is stiff once the flow has taken the area), solved for
        |Q_new| on [0, |rhs|] where the left side increases."""
        L = np.asarray(grad_u, float)
        E, W = 0.5 * (L + L.T), 0.5 * (L - L.T)
        Z = 32.0 + 23.0 * self.lam
        rhs = Q + h * (W @ Q - Q @ W + 60.0 * E / Z)
        n = float(np.linalg.norm(rhs))
        if n == 0.0:
            return rhs
        s = brentq(lambda x: x * (1.0 + h * 24.0 * (6.0 + self._tension_of_norm(x)) / Z) - n, 0.0, n,
                   xtol=1e-15, rtol=1e-13)
        return rhs * (s / n)

    def advance(self, grad_u: Callable[[float], np.ndarray], t0: float, t1: float) -> None:
        """Q from t0 to t1 under grad_u(t) by implicit Euler steps of at most STEP_STRAIN / |grad u|
        (the steady states are exact), then the modes over t1 - t0 at the new tension."""
        if t1 <= t0:
            return
        t = t0
        while t < t1:
            L = grad_u(t)
            h = min(t1 - t, STEP_STRAIN / max(1.0, float(np.linalg.norm(L))))
            self.Q = self._implicit_step(self.Q, grad_u(t + h), h)
            t += h
        Q = 0.5 * (self.Q + self.Q.T)
        self.Q = Q - np.trace(Q) / 3.0 * np.eye(3)
        self.modes.sigma_bar = self.tension(self.Q)
        self.modes.advance(t1 - t0)

    def ring_radius(self, u: np.ndarray | None = None) -> np.ndarray:
        """r on the grid's rings for mode amplitudes u (default: the current ones)."""
        d = self.grid.ring_directions
        mean = 1.0 + np.einsum("...i,ij,...j->...", d, self.Q, d)
        return mean + self.grid.ring_radius(self.modes.u if u is None else u)

    def surface(self, u: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Vertices (units of R) and faces of the current shape on the latitude-longitude mesh."""
        return self.grid.mesh(self.ring_radius(u))
