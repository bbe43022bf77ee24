"""Discrete linear prediction model of the trap, shared by the MPC and the Kalman filter.

Internal units: positions in um, pressures in kPa, time in s. State

    s = [x, y, d_x, d_y, xi]      (xi: the four regulators' discrete states, incl. input buffer)

over one control step Ts with the loop latency folded into the regulators' input delay:

    xi+  = Ad xi + Bd u,          pbar = Cavg xi + Davg u     (step-mean pressures, kPa)
    x+   = a_x x + b_x (G_x pbar + d_x),  a = e^{g Ts}, b = (e^{g Ts} - 1)/g,  g_x = eps, g_y = -eps
    d+   = d                      (unknown slow drift velocity, um/s)
    epsbar = g_s . pbar           (step-mean strain rate, 1/s)

The strain rate eps in a, b is a parameter of each step (the reference for the MPC, the
model-predicted value for the estimator), which keeps the model linear in s and u.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import block_diag

from ..constants import M_PER_UM, PA_PER_KPA
from ..device.crossslot import CrossSlot
from ..device.lti import DiscreteLTI, import_control
from ..device.regulator import PressureRegulator

KPA = PA_PER_KPA   # Pa per internal pressure unit (kPa)
UM = M_PER_UM      # m per internal length unit (um)


@dataclass
class TrapModel:
    """Prediction model for control period Ts_s (s) and loop latency latency_s (s)."""

    crossslot: CrossSlot
    regulator: PressureRegulator
    Ts_s: float
    latency_s: float
    reg: DiscreteLTI = field(init=False)

    def __post_init__(self) -> None:
        if not self.Ts_s > 0:
            raise ValueError(f"control_period_s: must be > 0 s, got {self.Ts_s}")
        if not self.latency_s >= 0:
            raise ValueError(f"latency_s: must be >= 0 s, got {self.latency_s}")
        one = self.regulator.discrete(self.Ts_s, self.latency_s)
        k = 4
        n1 = one.n_states
        # block-diagonal over the four ports (left, right, bottom, top)
        Ad = block_diag(*[one.Ad] * k)
        Bd = block_diag(*[one.Bd] * k)
        Cavg = block_diag(*[one.Cavg] * k)
        Davg = block_diag(*[one.Davg] * k)
        self.reg = DiscreteLTI(Ad, Bd, Cavg, Davg, self.Ts_s, k)
        self.n_reg_one = n1
        self.g_s = self.crossslot.strain_gain * KPA                 # 1/s per kPa
        self.G_t = self.crossslot.translation_gain * KPA / UM       # um/s per kPa

    @property
    def n_states(self) -> int:
        return 4 + self.reg.n_states

    def coefficients(self, eps_x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(a_x, b_x, a_y, b_y) for step strain rates eps_x (1/s)."""
        eps = np.atleast_1d(np.asarray(eps_x, dtype=float))
        out = []
        for g in (eps, -eps):
            z = g * self.Ts_s
            a = np.exp(z)
            with np.errstate(divide="ignore", invalid="ignore"):
                b = np.where(np.abs(z) > 1e-10, np.expm1(z) / np.where(g == 0, 1, g), self.Ts_s)
            out += [a, b]
        return tuple(out)  # type: ignore[return-value]

    def matrices(self, eps_x: float) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of s+ = A s + B u for one step with strain rate eps_x (1/s)."""
        ax, bx, ay, by = (c[0] for c in self.coefficients(eps_x))
        n = self.n_states
        A = np.zeros((n, n))
        B = np.zeros((n, 4))
        A[4:, 4:] = self.reg.Ad
        B[4:] = self.reg.Bd
        GC = self.G_t @ self.reg.Cavg
        GD = self.G_t @ self.reg.Davg
        A[0, 0] = ax
        A[0, 2] = bx
        A[0, 4:] = bx * GC[0]
        B[0] = bx * GD[0]
        A[1, 1] = ay
        A[1, 3] = by
        A[1, 4:] = by * GC[1]
        B[1] = by * GD[1]
        A[2, 2] = A[3, 3] = 1.0
        return A, B

    def to_control(self, eps_x_per_s: float = 0.0):
        """The trap linearised at a constant strain rate eps_x_per_s (1/s), as a discrete-time
        python-control ``StateSpace`` on the control period: inputs the four commanded
        pressures (Pa: left, right, bottom, top), outputs the centre x, y (um) at the start of
        each period and the period's mean strain rate eps_x (1/s); states as this model's
        (x, y in um, drift in um/s, the regulators' states and input buffers in kPa). This is
        the prediction model of the MPC and the Kalman filter. Needs python-control."""
        ct = import_control()
        A, B = self.matrices(eps_x_per_s)
        n = self.n_states
        C = np.zeros((3, n))
        C[0, 0] = C[1, 1] = 1.0
        C[2, 4:] = self.g_s @ self.reg.Cavg
        D = np.zeros((3, 4))
        D[2] = self.g_s @ self.reg.Davg
        states = ["x_um", "y_um", "drift_x_um_per_s", "drift_y_um_per_s"] + [f"regulator_{i}" for i in range(n - 4)]
        return ct.ss(A, B / KPA, C, D / KPA, self.Ts_s, name="trap",
                     inputs=[f"command_{p}_pa" for p in ("left", "right", "bottom", "top")],
                     outputs=["x_um", "y_um", "eps_x_per_s"], states=states)

    def mean_pressure_kpa(self, s: np.ndarray, u_kpa: np.ndarray) -> np.ndarray:
        return self.reg.Cavg @ s[4:] + self.reg.Davg @ u_kpa

    def mean_strain(self, s: np.ndarray, u_kpa: np.ndarray) -> float:
        """Model step-mean strain rate eps_x (1/s)."""
        return float(self.g_s @ self.mean_pressure_kpa(s, u_kpa))

    def rest_state(self, pressures_pa: np.ndarray, position_um=(0.0, 0.0)) -> np.ndarray:
        """State at rest with constant pressures (Pa) and the given position (um)."""
        u = np.asarray(pressures_pa, dtype=float) / KPA
        s = np.zeros(self.n_states)
        s[:2] = position_um
        s[4:] = self.reg.steady_state(u)
        return s

    def last_command_kpa(self, s: np.ndarray) -> np.ndarray:
        """u_{k-1} from the input buffer of each regulator block (kPa)."""
        return np.asarray(s)[self.last_command_index]

    @property
    def last_command_index(self) -> np.ndarray:
        """Indices in s of u_{k-1} (each regulator block is [x, u_{k-1}, u_{k-2}, ...])."""
        return np.array([4 + i * self.n_reg_one + self._one_nx for i in range(4)])

    @property
    def _one_nx(self) -> int:
        A, _, _, _ = self.regulator.state_space()
        return A.shape[0]
