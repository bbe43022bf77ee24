"""stokestrap: the Stokes-trap experiment around the vesicle, in SI units at its edges.

Cross-slot device and pressure regulators, MPC trap control, synthetic fluorescence camera,
image analysis of synthetic and real stacks, and closed-loop virtual experiments. It uses
``bisolver`` only through bisolver's public API, and imports nothing heavy until used.
"""
from __future__ import annotations

import bisolver  # noqa: F401  (first: importing bisolver shortens OpenBLAS's idle-thread spin before scipy loads)

import lazy_loader

__version__ = "0.1.0"

__getattr__, __dir__, __all__ = lazy_loader.attach(__name__, submod_attrs={
    # device and control
    "device.crossslot": ["CrossSlot"],
    "device.regulator": ["PressureRegulator"],
    "trap": ["run_trap"],
    # camera and imaging
    "camera": ["Camera", "render_frame"],
    "imaging.measure": ["measure"],
    "imaging.detect": ["detect_vesicles"],
    "imaging.fields": ["detect_stack"],
    "imaging.stack": ["read_stack"],
    "imaging.analyze": ["analyze_stack"],
    "imaging.flicker": ["flicker"],
    "camera.fluctuating": ["synthetic_flicker_stack"],
    # virtual experiments
    "scene": ["Scene"],
    "experiment": ["run_experiment"],
})
