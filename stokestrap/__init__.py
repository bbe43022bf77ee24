"""stokestrap: the Stokes-trap experiment around the vesicle, in SI units at its edges.

Cross-slot device and pressure regulators, MPC trap control, synthetic fluorescence camera,
image analysis of synthetic and real stacks, and closed-loop virtual experiments. It uses
``bisolver`` only through bisolver's public API, and imports nothing heavy until used.
"""
from __future__ import annotations

import bisolver  # noqa: F401  (first: importing bisolver shortens OpenBLAS's idle-thread spin before scipy loads)

from ._lazy import lazy_exports

__version__ = "0.1.0"

_EXPORTS = {
    # device and control (issue 5)
    "CrossSlot": "device.crossslot:CrossSlot",
    "PressureRegulator": "device.regulator:PressureRegulator",
    "run_trap": "trap:run_trap",
    # camera and imaging (issue 6)
    "Camera": "camera:Camera",
    "render_frame": "camera:render_frame",
    "measure": "imaging.measure:measure",
    "detect_vesicles": "imaging.detect:detect_vesicles",
    "read_stack": "imaging.stack:read_stack",
    "analyze_stack": "imaging.analyze:analyze_stack",
    # virtual experiments (issue 7)
    "Scene": "scene:Scene",
    "run_experiment": "experiment:run_experiment",
}

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
__all__ = sorted(_EXPORTS)
