"""Exact zero-order-hold discretisation of a continuous LTI system with an input delay.

dx/dt = A x + B u(t - delay), y = C x + D u(t - delay), u piecewise constant on steps of Ts.
With delay = m Ts + f (0 <= f < Ts) the input seen during step k is u_{k-m-1} on [0, f) and
u_{k-m} on [f, Ts). The discrete state is xi_k = [x_k, u_{k-1}, ..., u_{k-m-1}], so that
xi_{k+1} = Ad xi_k + Bd u_k and the step-averaged output (1/Ts) int y dt = Cavg xi_k + Davg u_k.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm


@dataclass(frozen=True)
class DiscreteLTI:
    """xi_{k+1} = Ad xi_k + Bd u_k; step-mean output ybar_k = Cavg xi_k + Davg u_k; Ts in s."""

    Ad: np.ndarray
    Bd: np.ndarray
    Cavg: np.ndarray
    Davg: np.ndarray
    Ts: float
    n_inputs: int

    @property
    def n_states(self) -> int:
        return self.Ad.shape[0]

    def steady_state(self, u: np.ndarray) -> np.ndarray:
        """State xi at rest under the constant input u (unit DC gain systems: x = u-shaped)."""
        u = np.atleast_1d(np.asarray(u, dtype=float))
        n = self.n_states
        lhs = np.eye(n) - self.Ad
        return np.linalg.lstsq(lhs, self.Bd @ u, rcond=None)[0]


def import_control():
    """python-control, imported when asked for (the optional extra ``stokestrap[control]``)."""
    try:
        import control
    except ImportError:   # pragma: no cover - depends on the environment
        raise ImportError("to_control() needs python-control: pip install stokestrap[control] "
                          "(or pip install control)") from None
    return control


def _integrals(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """Phi = e^{Ah}, Gam = int_0^h e^{As} ds B, Psi = int_0^h e^{As} ds, Lam = int_0^h Gam(s) ds."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A
    M[:n, n:] = B
    big = np.zeros((2 * (n + m), 2 * (n + m)))
    big[: n + m, : n + m] = M
    big[: n + m, n + m:] = np.eye(n + m)
    E = expm(big * h)
    eM = E[: n + m, : n + m]
    iM = E[: n + m, n + m:]
    return eM[:n, :n], eM[:n, n:], iM[:n, :n], iM[:n, n:]


def discretize(A, B, C, D, Ts: float, delay: float = 0.0) -> DiscreteLTI:
    """Exact ZOH discretisation with input delay (see module docstring). Ts, delay in s.

    A (n, n), B (n, nu), C (ny, n), D (ny, nu); n = 0 (a pure gain D) is allowed."""
    D = np.atleast_2d(np.asarray(D, dtype=float))
    ny, nu = D.shape
    A = np.atleast_2d(np.asarray(A, dtype=float)) if np.size(A) else np.zeros((0, 0))
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A: must be square, got shape {A.shape}")
    B = np.asarray(B, dtype=float).reshape(n, nu)
    C = np.asarray(C, dtype=float).reshape(ny, n)
    if Ts <= 0:
        raise ValueError(f"Ts: must be > 0 s, got {Ts}")
    if delay < 0:
        raise ValueError(f"delay: must be >= 0 s, got {delay}")
    m = int(np.floor(delay / Ts + 1e-9))
    f = max(delay - m * Ts, 0.0)
    if f < 1e-12 * Ts:
        f = 0.0
    nb = m + 1                       # buffered past inputs u_{k-1} .. u_{k-m-1}
    Bn = B if n else np.zeros((0, nu))
    Phi, _, Psi, _ = _integrals(A, Bn, Ts) if n else (np.zeros((0, 0)),) * 4
    if n:
        Phi_f, Gam_f, _, Lam_f = _integrals(A, Bn, f)
        Phi_r, Gam_r, Psi_r, Lam_r = _integrals(A, Bn, Ts - f)
        B_old = Phi_r @ Gam_f          # effect of the input held during [0, f)
        B_new = Gam_r
        I_old = Lam_f + Psi_r @ Gam_f  # its contribution to int x dt
        I_new = Lam_r
    else:
        B_old = B_new = I_old = I_new = np.zeros((0, nu))
    N = n + nb * nu
    Ad = np.zeros((N, N))
    Bd = np.zeros((N, nu))
    Cavg = np.zeros((ny, N))
    Davg = np.zeros((ny, nu))
    Ad[:n, :n] = Phi
    Cavg[:, :n] = C @ Psi / Ts
    sl = lambda j: slice(n + j * nu, n + (j + 1) * nu)  # buffer slot j holds u_{k-1-j}
    w_old, w_new = f / Ts, (Ts - f) / Ts
    # input applied on [0,f): u_{k-m-1} (slot m); on [f,Ts): u_{k-m} (current input if m == 0)
    Ad[:n, sl(m)] += B_old
    Cavg[:, sl(m)] += C @ I_old / Ts + D * w_old
    if m == 0:
        Bd[:n] += B_new
        Davg += C @ I_new / Ts + D * w_new
    else:
        Ad[:n, sl(m - 1)] += B_new
        Cavg[:, sl(m - 1)] += C @ I_new / Ts + D * w_new
    # shift the buffer: slot 0 <- u_k, slot j <- slot j-1
    Bd[sl(0)] = np.eye(nu)
    for j in range(1, nb):
        Ad[sl(j), sl(j - 1)] = np.eye(nu)
    return DiscreteLTI(Ad, Bd, Cavg, Davg, float(Ts), nu)
