"""Quasi-spherical vesicle theory: the l = 2 shape modes under a linear flow.

Leading-order small-deformation theory (Vlahovska & Gracia 2007; Misbah 2006; the seed
paper's Quasi-spherical phase diagrams section). The shape is r(n) = 1 + n.Q.n with Q a
symmetric traceless tensor (the five l = 2 modes). The excess area Delta = 4 pi (nu^(-2/3) - 1)
fixes |Q| (the tension is the Lagrange multiplier that keeps it fixed, absorbing the
bending relaxation, which is collinear with Q), so the modes move on a sphere:

    dQ/dt = W.Q - Q.W + alpha (E - (E:Q^) Q^),   alpha = 60 / (32 + 23 lambda),  Q^ = Q/|Q|

with E and W the rate of strain and vorticity of the imposed flow (solver units). |Q| is
set by the paper's maximal extension L_inf - 1 = sqrt(15/8) (nu^(-2/3) - 1)^(1/2): a shape
aligned with planar extension, Q = |Q| diag(1, -1, 0)/sqrt 2, has D = |Q|/sqrt 2 = L_inf - 1.
With this alpha, LAOE gives exactly the paper's closed form ``paper_D`` (tested), and its
phase boundaries are Eqs. CaDe1 and CaDe2. Valid for nu close to 1 and for D well below
L_inf - 1; it over-predicts the extension of real (nu ~ 0.8) vesicles, where the full BI
solver is needed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.integrate import solve_ivp

E2 = np.diag([1.0, -1.0, 0.0]) / np.sqrt(2.0)          # unit planar mode (x extended)
E_PROLATE_X = np.diag([2.0, -1.0, -1.0]) / np.sqrt(6.0)  # unit uniaxial mode along x
E_OBLATE_Z = np.diag([1.0, 1.0, -2.0]) / np.sqrt(6.0)    # unit oblate mode, axis z


def _check_nu(nu: float) -> float:
    if not 0.0 < nu < 1.0:
        raise ValueError(f"nu must be in (0, 1) for a deflated quasi-spherical vesicle, got {nu}")
    return float(nu)


def excess_area(nu: float) -> float:
    """Delta = 4 pi (nu^(-2/3) - 1)."""
    return 4.0 * np.pi * (nu ** (-2.0 / 3.0) - 1.0)


def max_extension(nu: float) -> float:
    """L_inf - 1 = sqrt(15/8) (nu^(-2/3) - 1)^(1/2): largest D of the theory."""
    return float(np.sqrt(15.0 / 8.0) * np.sqrt(_check_nu(nu) ** (-2.0 / 3.0) - 1.0))


def mobility(lam: float) -> float:
    """alpha = 60 / (32 + 23 lambda): l = 2 mode mobility (the factor 1/(32 + 23 lambda))."""
    if not lam >= 0:
        raise ValueError(f"lam must be >= 0, got {lam}")
    return 60.0 / (32.0 + 23.0 * lam)


def paper_D(t: np.ndarray, Ca: float, De: float, nu: float, lam: float = 1.0, A0: float = 0.0) -> np.ndarray:
    """The paper's semi-analytic D(t) in LAOE (Quasi-spherical phase diagrams section).

    D = (L-1) (1 - 2 / (1 + ((1+A0)/(1-A0)) exp(60/(pi(32+23 lam)) (Ca/De) (cos 2 pi De t - 1)/(L-1)))).
    A0 is the initial D over (L-1) (A0 = D(0)/(L_inf - 1)).
    """
    L1 = max_extension(nu)
    if not -1 < A0 < 1:
        raise ValueError(f"A0 must be in (-1, 1), got {A0}")
    x = 60.0 / (np.pi * (32.0 + 23.0 * lam)) * (Ca / De) / L1 * (np.cos(2 * np.pi * De * np.asarray(t)) - 1.0)
    return L1 * (1.0 - 2.0 / (1.0 + (1.0 + A0) / (1.0 - A0) * np.exp(x)))


def phase_boundaries(D0: float, lam: float = 1.0) -> tuple[float, float]:
    """Slopes Ca/De of the pulsating/reorienting (Eq. CaDe1) and reorienting/symmetrical (CaDe2) lines.

    D0 is the maximum deformation on the LAOE cycle (from runs at high Ca and De).
    """
    if not 0 < D0 < 1:
        raise ValueError(f"D0 must be in (0, 1), got {D0}")
    g = np.log((1 + D0) / (1 - D0))
    return float(np.pi * (32 + 23 * lam) / 120 * g), float(np.pi * (32 + 23 * lam) / 60 * g)


def exact_phase_boundaries(nu: float, A0: float, lam: float = 1.0) -> tuple[float, float]:
    """Ca/De of the regime boundaries of ``paper_D`` itself, without the A0 << 1 step.

    D_min = 0 (pulsating/reorienting) and |D_min| = D_max (reorienting/symmetrical) give
    Ca/De = pi (32 + 23 lam) (L-1) ln((1+A0)/(1-A0)) / 120 and twice that; for small A0,
    (L-1) ln((1+A0)/(1-A0)) ~ ln((1+D0)/(1-D0)) with D0 = A0 (L-1): Eqs. CaDe1, CaDe2.
    """
    if not 0 < A0 < 1:
        raise ValueError(f"A0 must be in (0, 1), got {A0}")
    g = max_extension(nu) * np.log((1 + A0) / (1 - A0))
    return float(np.pi * (32 + 23 * lam) / 120 * g), float(np.pi * (32 + 23 * lam) / 60 * g)


def planar_start(nu: float, A0: float) -> np.ndarray:
    """Q with D = A0 (L_inf - 1) in the x-y plane, the rest of |Q| in the z mode (the paper's start)."""
    E0 = np.diag([-1.0, -1.0, 2.0]) / np.sqrt(6.0)
    return np.sqrt(2.0) * max_extension(nu) * (A0 * E2 + np.sqrt(1.0 - A0 ** 2) * E0)


def _unit(Q: np.ndarray) -> np.ndarray:
    return Q / np.linalg.norm(Q)


@dataclass
class QuasiSphericalVesicle:
    """The five l = 2 modes of a quasi-spherical vesicle (solver units); a cheap vesicle model.

    ``Q`` starts prolate along x (the global equilibrium branch) unless given.
    """

    nu: float
    lam: float = 1.0
    Q: np.ndarray = field(default=None)  # type: ignore[assignment]
    shape: str = "prolate"

    def __post_init__(self) -> None:
        _check_nu(self.nu)
        mobility(self.lam)
        self.q_norm = np.sqrt(2.0) * max_extension(self.nu)
        if self.Q is None:
            if self.shape == "prolate":
                self.Q = self.q_norm * E_PROLATE_X
            elif self.shape == "oblate":
                self.Q = self.q_norm * E_OBLATE_Z
            else:
                raise ValueError(f"shape must be 'prolate' or 'oblate', got {self.shape!r}")
        else:
            Q = np.asarray(self.Q, float)
            if Q.shape != (3, 3) or not np.allclose(Q, Q.T) or abs(np.trace(Q)) > 1e-9:
                raise ValueError("Q must be a symmetric traceless (3, 3) tensor")
            self.Q = self.q_norm * _unit(Q)

    def rate(self, Q: np.ndarray, grad_u: np.ndarray) -> np.ndarray:
        """dQ/dt = W.Q - Q.W + alpha (E - (E:Q^)Q^) for the velocity gradient grad_u (3, 3)."""
        L = np.asarray(grad_u, float)
        E = 0.5 * (L + L.T)
        W = 0.5 * (L - L.T)
        Qh = _unit(Q)
        return W @ Q - Q @ W + mobility(self.lam) * (E - np.tensordot(E, Qh) * Qh)

    def advance(self, grad_u: Callable[[float], np.ndarray], t0: float, t1: float, rtol: float = 1e-8) -> None:
        """Integrate the modes from t0 to t1 under grad_u(t); |Q| is kept exactly."""
        if t1 <= t0:
            return

        def f(t, y):
            return self.rate(y.reshape(3, 3), grad_u(t)).ravel()

        sol = solve_ivp(f, (t0, t1), self.Q.ravel(), rtol=rtol, atol=1e-10 * self.q_norm, method="RK45")
        if not sol.success:
            raise RuntimeError(f"quasi-spherical integration failed: {sol.message}")
        Q = sol.y[:, -1].reshape(3, 3)
        Q = 0.5 * (Q + Q.T)
        Q -= np.trace(Q) / 3 * np.eye(3)
        self.Q = self.q_norm * _unit(Q)

    def radius(self, n: np.ndarray) -> np.ndarray:
        """r(n) = 1 + n.Q.n for unit directions n (k, 3)."""
        return 1.0 + np.einsum("ki,ij,kj->k", n, self.Q, n)

    def surface(self, level: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """A triangle mesh of r(n) = 1 + n.Q.n on the icosphere of ``level``."""
        from ..surface.mesh import icosphere
        n, f = icosphere(level)
        return n * self.radius(n)[:, None], f

    def lengths(self) -> tuple[float, float, float]:
        """Extents (lx, ly, lz) of r(n) = 1 + n.Q.n (sampled densely)."""
        v, _ = self.surface(4)
        ext = v.max(axis=0) - v.min(axis=0)
        return float(ext[0]), float(ext[1]), float(ext[2])

    def deformation(self) -> float:
        """D = (lx - ly)/(lx + ly); for Q in the x-y plane this is (Q_xx - Q_yy)/(2 + Q_xx + Q_yy)."""
        lx, ly, _ = self.lengths()
        return (lx - ly) / (lx + ly)


def simulate_quasispherical(nu: float, Ca: float, De: float, lam: float = 1.0, cycles: float = 4.0,
                            shape: str = "prolate", points_per_cycle: int = 200, A0: float | None = None,
                            linearised: bool = False):
    """(t, D) of the quasi-spherical model in LAOE.

    Starts from ``shape`` (prolate along x, or oblate about z), or from ``planar_start(nu, A0)``
    when A0 is given. D = (Q_xx - Q_yy)/(2 + Q_xx + Q_yy), the extents when a principal axis
    is along z; ``linearised=True`` gives (Q_xx - Q_yy)/2, the D of the paper's derivation.
    Note: at this order every orbit is periodic, so the limit cycle depends on the start
    (the full BI dynamics forget it; the theory does not).
    """
    if not cycles > 0:
        raise ValueError(f"cycles must be > 0, got {cycles}")
    Q0 = None if A0 is None else planar_start(nu, A0)
    v = QuasiSphericalVesicle(nu=nu, lam=lam, shape=shape, Q=Q0)
    t_end = cycles / De

    def grad(t):
        s = np.sin(2 * np.pi * De * t)
        return Ca * np.diag([-s, s, 0.0])

    t = np.linspace(0.0, t_end, int(np.ceil(cycles * points_per_cycle)) + 1)
    D = np.empty_like(t)
    for i, ti in enumerate(t):
        if i:
            v.advance(grad, t[i - 1], ti)
        Q = v.Q
        D[i] = (Q[0, 0] - Q[1, 1]) / (2.0 if linearised else 2.0 + Q[0, 0] + Q[1, 1])
    return t, D
