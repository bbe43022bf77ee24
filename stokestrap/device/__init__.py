"""Device models: the four-port cross-slot (pressures -> strain rate and translation) and the
pressure regulators (commanded -> effective pressure, with lag and dead time)."""
from __future__ import annotations

from .crossslot import CrossSlot, FlowState
from .lti import DiscreteLTI, discretize
from .regulator import PressureRegulator, step_metrics

__all__ = ["CrossSlot", "FlowState", "DiscreteLTI", "discretize", "PressureRegulator", "step_metrics"]
