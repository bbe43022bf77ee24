"""Pressure regulators (with the device's fluidic compliance) as a linear system with dead time.

Transfer function from commanded to effective driving pressure (unit DC gain):

    G(s) = exp(-theta s) [ (1 - beta) / (tau_f s + 1)^2  +  beta / (tau_s s + 1) ]

a fast, critically damped mode (the regulator's own loop) carrying most of the amplitude and a
slow compliance mode of small amplitude beta. One first-order lag cannot give both the 10-90 %
rise of ~20 ms and the 2 % settling of ~300 ms measured for the real device (seed paper,
Fig. S1); here tau_f and tau_s are *fitted* (scipy.optimize) so that the simulated unit step
has exactly the requested rise and settling times for the chosen theta and beta.
The "ideal" kind is G(s) = 1: no states, no lag, no cost.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq, least_squares

from .lti import DiscreteLTI, discretize, import_control

KINDS = ("lagged", "ideal")


def step_metrics(t_s: np.ndarray, y: np.ndarray, band: float = 0.02) -> tuple[float, float]:
    """(10-90 % rise time, settling time into +-band of the final value 1) from a sampled unit step.

    Crossings are linearly interpolated between samples; settling is the last time |y - 1| > band.
    """
    t_s = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)

    def first_cross(level: float) -> float:
        i = int(np.argmax(y >= level))
        if y[i] < level:
            return float("nan")
        if i == 0:
            return float(t_s[0])
        return float(t_s[i - 1] + (level - y[i - 1]) * (t_s[i] - t_s[i - 1]) / (y[i] - y[i - 1]))

    rise = first_cross(0.9) - first_cross(0.1)
    outside = np.nonzero(np.abs(y - 1.0) > band)[0]
    if outside.size == 0:
        return rise, float(t_s[0])
    j = int(outside[-1])
    if j + 1 >= y.size:
        return rise, float("nan")
    # interpolate the final exit from the band
    lvl = 1.0 - band if y[j] < 1.0 else 1.0 + band
    settle = float(t_s[j] + (lvl - y[j]) * (t_s[j + 1] - t_s[j]) / (y[j + 1] - y[j]))
    return rise, settle


def _analytic_step(t: np.ndarray, tau_f: float, tau_s: float, beta: float, theta: float) -> np.ndarray:
    tp = np.clip(np.asarray(t, dtype=float) - theta, 0.0, None)
    fast = 1.0 - (1.0 + tp / tau_f) * np.exp(-tp / tau_f)
    slow = 1.0 - np.exp(-tp / tau_s)
    return (1.0 - beta) * fast + beta * slow


def _analytic_metrics(tau_f: float, tau_s: float, beta: float, theta: float, band: float) -> tuple[float, float]:
    f = lambda t, lvl: _analytic_step(np.array([t]), tau_f, tau_s, beta, theta)[0] - lvl
    hi = theta + 50.0 * (tau_f + tau_s)
    t10 = brentq(f, theta, hi, args=(0.1,), xtol=1e-12)
    t90 = brentq(f, theta, hi, args=(0.9,), xtol=1e-12)
    ts = brentq(f, theta, hi, args=(1.0 - band,), xtol=1e-12)   # monotone response
    return t90 - t10, ts


@dataclass
class PressureRegulator:
    """One pressure channel: commanded -> effective pressure (Pa -> Pa), unit DC gain.

    rise_s: 10-90 % rise time (s, default 0.020); settle_s: settling time into the +-settle_band
    band (s, default 0.300); dead_time_s: pure delay theta (s); slow_fraction: amplitude beta of
    the slow compliance mode (settle_band < beta < 0.1); kind: "lagged" or "ideal".
    tau_fast_s and tau_slow_s are fitted on construction.
    """

    rise_s: float = 0.020
    settle_s: float = 0.300
    dead_time_s: float = 0.003
    slow_fraction: float = 0.08
    settle_band: float = 0.02
    kind: str = "lagged"
    tau_fast_s: float = field(init=False, default=float("nan"))
    tau_slow_s: float = field(init=False, default=float("nan"))

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind: must be one of {KINDS}, got {self.kind!r}")
        if self.kind == "ideal":
            self.dead_time_s = 0.0
            return
        if not 0.0 < self.settle_band < 0.1:
            raise ValueError(f"settle_band: must be in (0, 0.1), got {self.settle_band}")
        if not self.settle_band < self.slow_fraction < 0.1:
            # above 0.1 the fast mode alone never reaches 90 %, so the slow mode would set the rise
            raise ValueError(f"slow_fraction: must be in ({self.settle_band}, 0.1), got {self.slow_fraction}")
        if not 0.0 <= self.dead_time_s < 0.5 * self.rise_s:
            raise ValueError(f"dead_time_s: must be in [0, rise_s/2 = {0.5 * self.rise_s}), got {self.dead_time_s}")
        if not 1e-4 <= self.rise_s <= 1.0:
            raise ValueError(f"rise_s: must be in [1e-4, 1] s, got {self.rise_s}")
        if not 3.0 * self.rise_s <= self.settle_s <= 10.0:
            raise ValueError(f"settle_s: must be in [3 rise_s = {3 * self.rise_s}, 10] s, got {self.settle_s}")
        self.tau_fast_s, self.tau_slow_s = self._fit()

    def _fit(self) -> tuple[float, float]:
        beta, theta, band = self.slow_fraction, self.dead_time_s, self.settle_band
        tf0 = (self.rise_s) / 3.36
        ts0 = max(self.settle_s - theta, self.rise_s) / np.log(beta / band)

        def res(q: np.ndarray) -> np.ndarray:
            r, s = _analytic_metrics(np.exp(q[0]), np.exp(q[1]), beta, theta, band)
            return np.array([r / self.rise_s - 1.0, s / self.settle_s - 1.0])

        sol = least_squares(res, np.log([tf0, ts0]), xtol=1e-14, ftol=1e-14, gtol=1e-14)
        if np.max(np.abs(sol.fun)) > 1e-6:
            raise ValueError(
                f"settle_s/rise_s: no fast+slow regulator with dead_time_s={theta}, slow_fraction={beta} "
                f"gives rise {self.rise_s} s and settling {self.settle_s} s (residual {sol.fun})")
        return float(np.exp(sol.x[0])), float(np.exp(sol.x[1]))

    @classmethod
    def ideal(cls) -> "PressureRegulator":
        """A regulator with G(s) = 1 (no lag, no delay)."""
        return cls(kind="ideal")

    def state_space(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Continuous (A, B, C, D) without the dead time; states [fast1, fast2, slow] in Pa."""
        if self.kind == "ideal":
            return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
        tf, ts, b = self.tau_fast_s, self.tau_slow_s, self.slow_fraction
        A = np.array([[-1 / tf, 0, 0], [1 / tf, -1 / tf, 0], [0, 0, -1 / ts]])
        B = np.array([[1 / tf], [0.0], [1 / ts]])
        C = np.array([[0.0, 1 - b, b]])
        return A, B, C, np.zeros((1, 1))

    def discrete(self, Ts: float, extra_delay_s: float = 0.0) -> DiscreteLTI:
        """Exact ZOH model on steps of Ts (s), with dead time plus an extra input delay (s)."""
        A, B, C, D = self.state_space()
        return discretize(A, B, C, D, Ts, self.dead_time_s + extra_delay_s)

    def to_control(self, dt_s: float | None = None, pade_order: int = 5):
        """The regulator as a python-control ``StateSpace`` (commanded -> effective pressure, Pa -> Pa).

        dt_s None: continuous, G(s) of the module docstring with the dead time as a Pade
        approximant of ``pade_order`` (its magnitude is exact, its phase and the first few
        milliseconds of the step are approximate; 0 leaves the delay out). dt_s > 0: the
        exact zero-order-hold model on steps of dt_s with the dead time as an input buffer
        (``discrete``), whose samples equal ``step_response`` at k dt_s. Needs python-control
        (``pip install stokestrap[control]``)."""
        ct = import_control()
        names = dict(inputs=["command_pa"], outputs=["pressure_pa"], name="regulator")
        if dt_s is not None:
            if not dt_s > 0:
                raise ValueError(f"dt_s: must be > 0 s, got {dt_s}")
            if self.kind == "ideal":
                return ct.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1)), dt_s, **names)
            d = self.discrete(dt_s)
            C = np.zeros((1, d.n_states))
            C[0, :3] = self.state_space()[2][0]        # the output at the sample, not its step mean
            return ct.ss(d.Ad, d.Bd, C, np.zeros((1, 1)), dt_s, **names)
        A, B, C, D = self.state_space()
        if self.kind == "ideal":
            return ct.ss(A, B, C, D, **names)
        states = ["fast_1_pa", "fast_2_pa", "slow_pa"]
        if not (pade_order and self.dead_time_s > 0):
            return ct.ss(A, B, C, D, states=states, **names)
        from scipy.linalg import matrix_balance
        num, den = ct.pade(self.dead_time_s, int(pade_order))
        p = ct.tf2ss(ct.tf(num, den))
        Ap, T = matrix_balance(p.A, permute=False)        # the companion form spans 1e-3 .. 1e17
        Bp, Cp, Dp = np.linalg.solve(T, p.B), p.C @ T, p.D
        n, m = A.shape[0], Ap.shape[0]
        As = np.block([[A, B @ Cp], [np.zeros((m, n)), Ap]])  # delay (Pade) -> regulator
        Bs = np.vstack([B @ Dp, Bp])
        Cs = np.hstack([C, D @ Cp])
        return ct.ss(As, Bs, Cs, D @ Dp, states=states + [f"delay_{i + 1}" for i in range(m)], **names)

    def step_response(self, t_s) -> np.ndarray:
        """Response to a unit step commanded at t = 0, at times t_s (s); analytic."""
        t = np.asarray(t_s, dtype=float)
        if self.kind == "ideal":
            return (t >= 0).astype(float)
        return _analytic_step(t, self.tau_fast_s, self.tau_slow_s, self.slow_fraction, self.dead_time_s) * (t >= 0)

    def simulate(self, u: np.ndarray, dt_s: float) -> np.ndarray:
        """Discrete-time simulation: u[k] held on [k dt, (k+1) dt); returns the output at k dt."""
        u = np.asarray(u, dtype=float)
        sys = self.discrete(dt_s)
        if self.kind == "ideal":
            return u.copy()
        n = 3
        C = np.zeros(sys.n_states)
        C[:n] = self.state_space()[2][0]
        xi = sys.steady_state(np.array([u[0] * 0.0]))
        out = np.empty_like(u)
        for k, uk in enumerate(u):
            out[k] = C @ xi
            xi = sys.Ad @ xi + sys.Bd[:, 0] * uk
        return out
