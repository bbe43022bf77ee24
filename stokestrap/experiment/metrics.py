"""What a virtual experiment reports beyond the trap's metrics: the errors of the measured shape,
the wall time each component took, and the effects it simulated.

Shape errors are measured minus true, over the control periods whose frame measured something:
``<q>_rms_error`` and ``<q>_max_error`` for q = D, nu, a_um during the LAOE cycles (t >= 0), and
``<q>_equilibration_rms_error`` for nu and a_um during the zero-flow equilibration (t < 0), where
the vesicle is axisymmetric and the solid-of-revolution reconstruction holds, which is when the
experiment takes them (paper, Methods).
"""
from __future__ import annotations

import math
import sys
from typing import Any

import numpy as np

from ..scene import Scene

SHAPE_QUANTITIES = (("D", "D_true", "D_measured"), ("nu", "nu_true", "nu_measured"),
                    ("a_um", "a_true_um", "a_measured_um"))   # (metric name, true series, measured series)


class ComponentTimer:
    """Accumulated wall time (s) per named component."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def add(self, name: str, dt: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + dt


def _measured_errors(series: dict[str, np.ndarray], rows: np.ndarray, true_key: str, measured_key: str) -> np.ndarray:
    """measured - true on the selected rows, where a measurement exists."""
    e = series[measured_key][rows] - series[true_key][rows]
    return e[np.isfinite(e)]


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e ** 2))) if len(e) else math.nan


def shape_error_metrics(series: dict[str, np.ndarray]) -> dict[str, float]:
    """Errors of the measured D, nu, a against the truth (see the module docstring), the fraction of
    LAOE periods that measured D, and the range of the true D."""
    out = {}
    lab = (series["t_s"] >= 0)
    for name, true_key, measured_key in SHAPE_QUANTITIES:
        e = _measured_errors(series, lab, true_key, measured_key)
        out[f"{name}_rms_error"] = _rms(e)
        out[f"{name}_max_error"] = float(np.max(np.abs(e))) if len(e) else math.nan
    equilibration = series["t_s"] < 0
    for name, true_key, measured_key in SHAPE_QUANTITIES[1:]:
        out[f"{name}_equilibration_rms_error"] = _rms(_measured_errors(series, equilibration, true_key, measured_key))
    out["frames_measured_fraction"] = float(np.mean(np.isfinite(series["D_measured"][lab]))) if lab.any() else 0.0
    out["D_true_max"] = float(np.nanmax(series["D_true"][lab])) if lab.any() else math.nan
    out["D_true_min"] = float(np.nanmin(series["D_true"][lab])) if lab.any() else math.nan
    return out


def simulated_effects(scene: Scene, frames_rendered: int) -> dict[str, Any]:
    """The components the scene called for (Scene.needs), the vesicle model, whether the BI
    solver and the renderer were loaded at all (from sys.modules), and the frames rendered."""
    effects: dict[str, Any] = dict(scene.needs())
    effects["vesicle_model"] = scene.vesicle.model
    effects["bi_solver_loaded"] = "bisolver.dynamics.stepper" in sys.modules
    effects["renderer_loaded"] = "stokestrap.camera.render" in sys.modules
    effects["frames_rendered"] = frames_rendered
    return effects
