"""Closed-loop virtual LAOE experiments composed from a Scene, building only what it names.

- ``build``: the factory: the vesicle model, the camera (rendered imaging only), the cross-slot
  and the trap configuration the scene names, nothing else;
- ``sensing``: ``SceneSensor``, what the loop measures every control period (shape sync, true
  centre + noise or frame -> measure) and the true and measured shape it records;
- ``recording``: ``ExperimentRow`` (one per control period), ``SERIES``, ``ExperimentWriter``
  (HDF5 as the run goes, crash safe), ``read_experiment``;
- ``metrics``: shape errors, wall time per component, the effects simulated;
- ``run``: ``run_experiment`` and its ``ExperimentResult``.
"""
from __future__ import annotations

from .build import Components, build_camera, build_components, build_crossslot, build_trap_config, build_vesicle
from .metrics import ComponentTimer, shape_error_metrics, simulated_effects
from .recording import SERIES, ExperimentRow, ExperimentWriter, read_experiment, stack_rows
from .run import ExperimentResult, run_experiment
from .sensing import NOT_MEASURED, SceneMeasurement, SceneSensor, ShapeDescriptors

__all__ = ["Components", "build_camera", "build_components", "build_crossslot", "build_trap_config", "build_vesicle",
           "ComponentTimer", "shape_error_metrics", "simulated_effects",
           "SERIES", "ExperimentRow", "ExperimentWriter", "read_experiment", "stack_rows",
           "ExperimentResult", "run_experiment",
           "NOT_MEASURED", "SceneMeasurement", "SceneSensor", "ShapeDescriptors"]
