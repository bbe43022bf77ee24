"""Build the components a scene names, and nothing else.

Each builder imports its component's module only when the scene calls for it: a tracer scene
never imports the BI solver (vesicle_models imports bisolver lazily, and only the "bi" model
builds a bisolver.Stepper), a scene with imaging off never imports the camera or the image
pipeline; tests/test_experiment.py checks it through sys.modules.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..config import construct
from ..constants import M_PER_UM
from ..device.crossslot import CrossSlot
from ..scene import Scene
from .metrics import ComponentTimer
from .sensing import SceneSensor

if TYPE_CHECKING:     # imported when a scene calls for them, not before
    from ..camera import Camera
    from ..trap import TrapConfig
    from ..vesicle_models import TracerVesicle

NO_BLEACHING_S = 1e12     # bleach time standing for "no photobleaching" (the signal decays by t / 1e12)


def build_vesicle(scene: Scene) -> TracerVesicle:
    """The vesicle model the scene names (a TracerVesicle or one of its shaped subclasses)."""
    from ..vesicle_models import TracerVesicle
    from ..vesicle_point import PointVesicle

    v = scene.vesicle
    centre = PointVesicle(radius_um=v.radius_um, viscosity_pa_s=scene.fluid.viscosity_pa_s,
                          kT_j=scene.kt_j, brownian=scene.effects.brownian,
                          position_m=np.array([v.x0_um, v.y0_um]) * M_PER_UM)
    common = dict(centre=centre, tau_b_s=scene.time_unit_s)
    if v.model == "tracer":
        return TracerVesicle(centre=centre)
    if v.model == "rigid":
        from ..vesicle_models import RigidSphereVesicle
        return RigidSphereVesicle(level=v.level, **common)
    if v.model == "quasi-spherical" and scene.effects.thermal:
        from ..vesicle_models import ThermalQuasiSphericalModel
        return ThermalQuasiSphericalModel(nu=v.nu, lam=v.lam, shape=v.shape, level=v.level,
                                          kT=1.0 / scene.fluid.kappa_kt, seed=scene.output.seed,
                                          t_shape_s=-scene.protocol.equilibration_s, **common)   # fluctuates from the start
    if v.model == "quasi-spherical":
        from ..vesicle_models import QuasiSphericalModel
        return QuasiSphericalModel(nu=v.nu, lam=v.lam, shape=v.shape, level=v.level, **common)
    if v.model == "droplet":
        from ..vesicle_models import DropletModel
        return DropletModel(lam=v.lam, level=v.level, tol=v.tol, **common)
    from ..vesicle_models import BoundaryIntegralModel
    return BoundaryIntegralModel(nu=v.nu, lam=v.lam, shape=v.shape, level=v.level, tol=v.tol,
                                 strong_flow=v.solver == "strong-flow", **common)


def build_camera(scene: Scene) -> Camera | None:
    """The scene's stokestrap.Camera when imaging is rendered (photobleaching off: an infinite
    bleach time unless the camera table sets one), else None (nothing imported)."""
    if scene.imaging.mode != "rendered":
        return None
    from ..camera import Camera
    cam_kw = scene.imaging.camera.given()
    if not scene.effects.photobleaching:
        cam_kw.setdefault("bleach_time_s", NO_BLEACHING_S)
    return construct("imaging.camera", Camera, cam_kw)


def build_crossslot(scene: Scene) -> CrossSlot:
    """The scene's cross-slot: its [device.crossslot] geometry in the scene's fluid."""
    return construct("device.crossslot", CrossSlot, {**scene.device.crossslot.given(),
                                                     "viscosity_pa_s": scene.fluid.viscosity_pa_s})


def build_trap_config(scene: Scene) -> TrapConfig:
    """The trap.TrapConfig of the scene's protocol, device, controller and effects."""
    from ..trap import TrapConfig
    c = scene.controller
    kw: dict[str, Any] = dict(
        period_s=scene.period_s, eps0_per_s=scene.eps0_per_s, cycles=scene.protocol.cycles,
        radius_um=scene.vesicle.radius_um, controller=c.type, regulators=scene.device.regulators,
        centroid_noise_um=scene.effects.centroid_noise_um, seed=scene.output.seed,
        control_period_s=c.period_s, settle_s=scene.protocol.equilibration_s,
        pressure_noise_pa=scene.device.pressure_noise_pa, brownian=scene.effects.brownian,
        viscosity_pa_s=scene.fluid.viscosity_pa_s,
        initial_position_um=(scene.vesicle.x0_um, scene.vesicle.y0_um))
    if c.type in ("mpc", "pi"):
        kw[c.type] = c.settings      # an MPCConfig or a PIConfig (scene.controller_settings)
    return TrapConfig(**kw)


@dataclass
class Components:
    """What one virtual experiment runs: the trap's configuration, the cross-slot, the vesicle
    model and the sensor."""

    trap_config: TrapConfig
    crossslot: CrossSlot
    vesicle: TracerVesicle
    sensor: SceneSensor


def build_components(scene: Scene, timer: ComponentTimer) -> Components:
    """Every component of the scene (see the module docstring for what is not built)."""
    return Components(trap_config=build_trap_config(scene), crossslot=build_crossslot(scene),
                      vesicle=build_vesicle(scene),
                      sensor=SceneSensor(scene, timer, camera=build_camera(scene)))
