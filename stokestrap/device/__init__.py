"""Device models: the four-port cross-slot (pressures -> strain rate and translation) and the
pressure regulators (commanded -> effective pressure, with lag and dead time), composed as
the DevicePlant the loop advances."""
from __future__ import annotations

from .crossslot import CrossSlot, FlowState
from .lti import DiscreteLTI, discretize
from .plant import DevicePlant
from .regulator import PressureRegulator, step_metrics

__all__ = ["CrossSlot", "FlowState", "DevicePlant", "DiscreteLTI", "discretize", "PressureRegulator", "step_metrics"]
