"""What the trap loop senses in a virtual experiment: the vesicle's centre, and its shape.

Every control period ``SceneSensor(t_s, vesicle, rng)`` brings the shape up to t_s under the
realised gradient (``vesicle.sync``), then gives the controller the centre (m): with imaging
off, the true centre plus Gaussian noise (trap.NoisyCentroid); with rendered imaging, the
centroid ``imaging.measure`` finds in a frame ``camera.render_frame`` made of the current
surface (None when that frame measured nothing, or in periods between frames). It keeps the
true and the measured shape descriptors of the period for the recorder.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..constants import M_PER_UM
from ..scene import Scene
from .metrics import ComponentTimer

TRACER_MESH_LEVEL = 3     # a tracer is drawn as an icosphere of its radius for the camera


@dataclass(frozen=True)
class ShapeDescriptors:
    """D = (lx - ly)/(lx + ly), reduced volume nu and equivalent radius a (um); NaN: not measured."""

    D: float = math.nan
    nu: float = math.nan
    a_um: float = math.nan


NOT_MEASURED = ShapeDescriptors()


@dataclass
class SceneSensor:
    """The loop's sensor (a trap.Sensor): syncs the shape, then true centre + noise or frame -> measure.

    camera: the scene's Camera when imaging is rendered (experiment.build.build_camera), else
    None. After each call, ``true_shape`` and ``measured_shape`` describe that period, and
    ``frames`` holds the rendered frames when the scene saves them.
    """

    scene: Scene
    timer: ComponentTimer
    camera: Any = None
    frames: list = field(default_factory=list)
    true_shape: ShapeDescriptors = NOT_MEASURED
    measured_shape: ShapeDescriptors = NOT_MEASURED
    periods: int = 0            # control periods sensed
    frames_rendered: int = 0
    previous: Any = None        # last good imaging.Measurement: measure()'s tracked fast path

    def __post_init__(self) -> None:
        if self.scene.imaging.mode == "rendered" and self.camera is None:
            raise ValueError("camera: a rendered scene needs its Camera (stokestrap.experiment.build_camera(scene))")
        from ..trap import NoisyCentroid
        self._noisy_centroid = NoisyCentroid(self.scene.effects.centroid_noise_um)

    def __call__(self, t_s: float, vesicle: Any, rng: np.random.Generator) -> np.ndarray | None:
        t0 = time.perf_counter()
        vesicle.sync(t_s)
        self.timer.add("shape", time.perf_counter() - t0)
        self.true_shape = ShapeDescriptors(D=float(vesicle.true_D), nu=float(vesicle.true_nu),
                                           a_um=float(vesicle.true_a_um))
        self.measured_shape = NOT_MEASURED
        self.periods += 1
        if self.camera is None:
            return self._noisy_centroid(t_s, vesicle, rng)
        if (self.periods - 1) % self.scene.imaging.frame_every:
            return None   # no frame this period: the estimator predicts
        centre_m, self.measured_shape = self._from_frame(t_s, vesicle, rng)
        return centre_m

    def _from_frame(self, t_s: float, vesicle: Any, rng: np.random.Generator
                    ) -> tuple[np.ndarray | None, ShapeDescriptors]:
        from ..camera import render_frame
        from ..imaging.measure import measure
        t0 = time.perf_counter()
        if getattr(vesicle, "has_shape", False):
            v_um, f = vesicle.surface_um()
        else:
            import bisolver
            s, f = bisolver.icosphere(TRACER_MESH_LEVEL)
            v_um = s * vesicle.radius_um + np.array([*(np.asarray(vesicle.position_m) / M_PER_UM), 0.0])
        since_start_s = max(t_s + self.scene.protocol.equilibration_s, 0.0)
        drift = self.scene.effects.out_of_plane_drift_um_per_s * since_start_s
        # illumination so far: one exposure per rendered control period
        illum_s = since_start_s * self.camera.exposure_s / (self.scene.controller.period_s * self.scene.imaging.frame_every)
        frame = render_frame(v_um, f, self.camera, focal_z_um=-drift, rng=rng, elapsed_s=illum_s)
        self.frames_rendered += 1
        t1 = time.perf_counter()
        m = measure(frame, self.camera.pixel_size_um, previous=self.previous)
        t2 = time.perf_counter()
        self.timer.add("render", t1 - t0)
        self.timer.add("measure", t2 - t1)
        if self.scene.imaging.save_frames:
            self.frames.append(frame)
        if not m.ok:
            return None, NOT_MEASURED
        self.previous = m
        return np.array([m.x_um, m.y_um]) * M_PER_UM, ShapeDescriptors(D=m.D, nu=m.nu, a_um=m.a_um)


SceneMeasurement = SceneSensor   # the old name, kept working
