"""Trap control: prediction model, Kalman estimator, MPC (casadi), PI baseline, metrics.

Every controller offers ``command(t_s, obs) -> pressures_pa`` within ``PressureLimits``
(both in control.base)."""
from __future__ import annotations

from .base import Controller, LAOEReference, Observation, PressureLimits
from .estimator import EstimatorConfig, KalmanFilter, TrapEstimator
from .model import TrapModel
from .pi import FeedforwardController, PIConfig, PIController

__all__ = ["Controller", "LAOEReference", "Observation", "EstimatorConfig", "KalmanFilter", "TrapEstimator",
           "TrapModel", "FeedforwardController", "PIConfig", "PIController", "PressureLimits",
           "MPCConfig", "MPCController"]


def __getattr__(name: str):
    if name in ("MPCConfig", "MPCController"):   # casadi is imported only when the MPC is used
        from . import mpc
        return getattr(mpc, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
