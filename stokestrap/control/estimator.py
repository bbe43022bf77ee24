"""Kalman filter for the delayed, noisy vesicle position.

Generic linear time-varying filter  s+ = A s + B u + w,  z = H s + v  (w ~ N(0, Q), v ~ N(0, R)),
and ``TrapEstimator`` which runs it on the trap model (control.model): position, unknown drift
velocity and the regulators' states (propagated from the known commands, zero process noise).
The loop latency sits in the regulators' input buffer, so a measurement taken at t_k is fused
with the state at t_k while commands still in flight are already accounted for.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .model import TrapModel


class KalmanFilter:
    """Linear Kalman filter with state s (n,) and covariance P (n, n)."""

    def __init__(self, s0: np.ndarray, P0: np.ndarray) -> None:
        self.s = np.asarray(s0, dtype=float).copy()
        self.P = np.asarray(P0, dtype=float).copy()
        if self.P.shape != (self.s.size, self.s.size):
            raise ValueError(f"P0: must have shape {(self.s.size,) * 2}, got {self.P.shape}")

    def predict(self, A: np.ndarray, B: np.ndarray, u: np.ndarray, Q: np.ndarray) -> None:
        """Time update s <- A s + B u, P <- A P A^T + Q."""
        self.s = A @ self.s + B @ u
        self.P = A @ self.P @ A.T + Q

    def update(self, z: np.ndarray, H: np.ndarray, R: np.ndarray) -> np.ndarray:
        """Measurement update (Joseph form); returns the innovation."""
        innov = np.asarray(z, dtype=float) - H @ self.s
        S = H @ self.P @ H.T + R
        K = np.linalg.solve(S, H @ self.P).T
        self.s = self.s + K @ innov
        IKH = np.eye(self.s.size) - K @ H
        self.P = IKH @ self.P @ IKH.T + K @ R @ K.T
        return innov


@dataclass
class EstimatorConfig:
    """Noise model of the filter. measurement_noise_um: centroid noise (um, > 0);
    position_noise_um2_per_s: position diffusion (um^2/s; 2 D of Stokes-Einstein plus model
    error); drift_noise_um2_per_s3: random-walk intensity of the drift velocity; initial
    uncertainties in um and um/s."""

    measurement_noise_um: float = 0.02
    position_noise_um2_per_s: float = 0.01
    drift_noise_um2_per_s3: float = 1e-4
    initial_position_um: float = 1.0
    initial_drift_um_per_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("measurement_noise_um", "position_noise_um2_per_s", "drift_noise_um2_per_s3",
                     "initial_position_um", "initial_drift_um_per_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be > 0, got {v}")


class TrapEstimator:
    """Kalman filter on the trap model; positions in um, commands in kPa (model units)."""

    def __init__(self, model: TrapModel, s0: np.ndarray, cfg: EstimatorConfig) -> None:
        self.model = model
        self.cfg = cfg
        n = model.n_states
        P0 = np.zeros((n, n))
        P0[0, 0] = P0[1, 1] = cfg.initial_position_um ** 2
        P0[2, 2] = P0[3, 3] = cfg.initial_drift_um_per_s ** 2
        self.kf = KalmanFilter(s0, P0)
        Ts = model.Ts_s
        self.Q = np.zeros((n, n))
        self.Q[0, 0] = self.Q[1, 1] = cfg.position_noise_um2_per_s * Ts
        self.Q[2, 2] = self.Q[3, 3] = cfg.drift_noise_um2_per_s3 * Ts
        self.H = np.zeros((2, n))
        self.H[0, 0] = self.H[1, 1] = 1.0
        self.R = np.eye(2) * cfg.measurement_noise_um ** 2

    @property
    def state(self) -> np.ndarray:
        return self.kf.s

    @property
    def position_um(self) -> np.ndarray:
        return self.kf.s[:2].copy()

    def update(self, z_um: Optional[np.ndarray]) -> None:
        """Fuse a position measurement (um); None (missed frame) skips the update."""
        if z_um is not None:
            self.kf.update(np.asarray(z_um, dtype=float), self.H, self.R)

    def predict(self, u_kpa: np.ndarray) -> float:
        """Propagate one control step with command u (kPa); returns the model strain rate used."""
        eps = self.model.mean_strain(self.kf.s, u_kpa)
        A, B = self.model.matrices(eps)
        self.kf.predict(A, B, u_kpa, self.Q)
        return eps
