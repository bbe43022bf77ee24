"""Closed-loop virtual LAOE experiments composed from a Scene, building only what it names.

Every control period of the trap loop (``trap.run_trap``): the shape (if any) is brought up
to date under the realised velocity gradient; the controller's measurement is either the true
centre plus noise (imaging off) or a rendered frame measured by the image pipeline; the
estimator, the controller, the regulators and the cross-slot act; the vesicle advances. Each
control step is appended to an HDF5 file as it happens (so a killed run keeps everything up to
then), and the result records which effects were simulated and the wall time of each component.
"""
from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .constants import M_PER_UM, MS_PER_S
from .scene import Scene



class ComponentTimer:
    """Accumulated wall time (s) per named component."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}

    def add(self, name: str, dt: float) -> None:
        self.seconds[name] = self.seconds.get(name, 0.0) + dt


# --- vesicle model -------------------------------------------------------------------------------

def build_vesicle(scene: Scene):
    """The vesicle model the scene names (imports the BI solver only for model = 'bi')."""
    from .vesicle_models import TracerVesicle
    from .vesicle_point import PointVesicle

    v = scene.vesicle
    centre = PointVesicle(radius_um=v.radius_um, viscosity_pa_s=scene.fluid.viscosity_pa_s,
                          kT_j=scene.kt_j, brownian=scene.effects.brownian,
                          position_m=np.array([v.x0_um, v.y0_um]) * M_PER_UM)
    common = dict(centre=centre, tau_b_s=scene.bending_time_s)
    if v.model == "tracer":
        return TracerVesicle(centre=centre)
    if v.model == "rigid":
        from .vesicle_models import RigidSphereVesicle
        return RigidSphereVesicle(level=v.level, **common)
    if v.model == "quasi-spherical":
        from .vesicle_models import QuasiSphericalModel
        return QuasiSphericalModel(nu=v.nu, lam=v.lam, shape=v.shape, level=v.level, **common)
    from .vesicle_models import BoundaryIntegralModel
    return BoundaryIntegralModel(nu=v.nu, lam=v.lam, shape=v.shape, level=v.level, tol=v.tol, **common)


# --- measurement -------------------------------------------------------------------------------------

@dataclass
class SceneMeasurement:
    """The loop's measurement: syncs the shape, then true centre + noise or render -> measure.

    Keeps the latest true and measured shape descriptors for the recorder.
    """

    scene: Scene
    timer: ComponentTimer
    camera: Any = None
    frames: list = field(default_factory=list)
    last: dict = field(default_factory=dict)
    k: int = 0
    previous: Any = None   # last good Measurement: measure()'s tracked fast path

    def __post_init__(self) -> None:
        if self.scene.imaging.mode == "rendered":
            from .camera import Camera
            cam_kw = dict(self.scene.imaging.camera)
            if "shape" in cam_kw:
                cam_kw["shape"] = tuple(cam_kw["shape"])
            if not self.scene.effects.photobleaching:
                cam_kw.setdefault("bleach_time_s", 1e12)   # photobleaching off: no decay
            try:
                self.camera = Camera(**cam_kw)
            except TypeError as exc:
                raise ValueError(f"imaging.camera: {exc}") from None

    def __call__(self, t_s: float, vesicle: Any, rng: np.random.Generator):
        t0 = time.perf_counter()
        vesicle.sync(t_s)
        t1 = time.perf_counter()
        self.timer.add("shape", t1 - t0)
        true = {"D": float(vesicle.true_D), "nu": float(vesicle.true_nu), "a_um": float(vesicle.true_a_um)}
        meas = {"D": math.nan, "nu": math.nan, "a_um": math.nan}
        self.k += 1
        if self.camera is None or (self.k - 1) % self.scene.imaging.frame_every:
            if self.camera is None:
                z = np.asarray(vesicle.position_m, float)[:2] + \
                    self.scene.effects.centroid_noise_um * M_PER_UM * rng.standard_normal(2)
            else:
                z = None   # no frame this period: the estimator predicts
        else:
            z, meas = self._from_frame(t_s, vesicle, rng)
        self.last = {"true": true, "measured": meas}
        return z

    def _from_frame(self, t_s: float, vesicle: Any, rng: np.random.Generator):
        from .camera import render_frame
        from .imaging.measure import measure
        t0 = time.perf_counter()
        if getattr(vesicle, "has_shape", False):
            v_um, f = vesicle.surface_um()
        else:   # a tracer is drawn as a sphere of its radius so the camera has something to see
            import bisolver
            s, f = bisolver.icosphere(3)
            v_um = s * vesicle.radius_um + np.array([*(np.asarray(vesicle.position_m) / M_PER_UM), 0.0])
        since_start_s = max(t_s + self.scene.protocol.equilibration_s, 0.0)
        drift = self.scene.effects.out_of_plane_drift_um_per_s * since_start_s
        # illumination so far: one exposure per rendered control period
        illum_s = since_start_s * self.camera.exposure_s / (self.scene.controller.period_s * self.scene.imaging.frame_every)
        frame = render_frame(v_um, f, self.camera, focal_z_um=-drift, rng=rng, elapsed_s=illum_s)
        t1 = time.perf_counter()
        m = measure(frame, self.camera.pixel_size_um, previous=self.previous)
        t2 = time.perf_counter()
        self.timer.add("render", t1 - t0)
        self.timer.add("measure", t2 - t1)
        if self.scene.imaging.save_frames:
            self.frames.append(frame)
        if not m.ok:
            return None, {"D": math.nan, "nu": math.nan, "a_um": math.nan}
        self.previous = m
        return np.array([m.x_um, m.y_um]) * M_PER_UM, {"D": m.D, "nu": m.nu, "a_um": m.a_um}


# --- recorder ---------------------------------------------------------------------------------------

SERIES = {  # name -> width (1 = scalar)
    "t_s": 1, "position_um": 2, "measured_um": 2, "estimate_um": 2, "command_pa": 4, "pressure_pa": 4,
    "eps_x_per_s": 1, "eps_ref_per_s": 1, "D_true": 1, "D_measured": 1, "nu_true": 1, "nu_measured": 1,
    "a_true_um": 1, "a_measured_um": 1, "solve_ms": 1,
}


class ExperimentWriter:
    """Appends one row per control step to an HDF5 file and flushes it (crash-safe)."""

    def __init__(self, path: str | Path, scene: Scene) -> None:
        import json

        import h5py
        from . import __version__
        self.path = Path(path)
        self.h = h5py.File(self.path, "w")
        for name, w in SERIES.items():
            shape = (0,) if w == 1 else (0, w)
            self.h.create_dataset(name, shape=shape, maxshape=(None,) + shape[1:], dtype="f8",
                                  chunks=(256,) + shape[1:])
        self.h.attrs["scene"] = json.dumps(scene.to_dict())
        self.h.attrs["package_version"] = __version__
        self.h.attrs["n_rows"] = 0
        self.n = 0
        self.h.flush()

    def append(self, row: dict[str, Any]) -> None:
        n = self.n
        for name in SERIES:
            d = self.h[name]
            d.resize((n + 1,) + d.shape[1:])
            d[n] = row.get(name, np.nan)
        self.n = n + 1
        self.h.attrs["n_rows"] = self.n
        if self.n % 10 == 0:
            self.h.flush()

    def finish(self, attrs: dict[str, Any], frames: list | None = None) -> None:
        import json
        for k, v in attrs.items():
            self.h.attrs[k] = v if isinstance(v, (int, float, str, bool, np.number)) else json.dumps(v, default=str)
        if frames:
            self.h.create_dataset("frames", data=np.asarray(frames), compression="gzip", compression_opts=1)
        self.h.flush()

    def close(self) -> None:
        if self.h.id.valid:
            self.h.flush()
            self.h.close()


def read_experiment(path: str | Path) -> dict[str, np.ndarray]:
    """The time series of an experiment file (partial files included) as a dict of arrays."""
    import h5py
    with h5py.File(path, "r") as h:
        n = int(h.attrs.get("n_rows", len(h["t_s"])))
        out = {k: h[k][:n] for k in SERIES if k in h}
        out["attrs"] = dict(h.attrs)
    return out


# --- result --------------------------------------------------------------------------------------------

@dataclass
class ExperimentResult:
    """What a virtual experiment produced: series (per control step), metrics, effects, timings."""

    scene: Scene
    series: dict[str, np.ndarray]
    metrics: dict[str, Any]
    effects: dict[str, Any]
    timings_s: dict[str, float]
    trap: Any = None
    path: Path | None = None

    def to_hdf5(self, path: str | Path) -> Path:
        """Write (or copy) the full record to ``path``."""
        w = ExperimentWriter(path, self.scene)
        n = len(self.series["t_s"])
        for i in range(n):
            w.append({k: v[i] for k, v in self.series.items() if k in SERIES})
        w.finish({"metrics": self.metrics, "effects": self.effects, "timings_s": self.timings_s})
        w.close()
        return Path(path)


def _d_metrics(series: dict[str, np.ndarray]) -> dict[str, float]:
    """Errors of the measured D, nu, a against the truth (LAOE phase, frames that measured)."""
    out = {}
    lab = (series["t_s"] >= 0)
    for name, tkey, mkey in (("D", "D_true", "D_measured"), ("nu", "nu_true", "nu_measured"),
                             ("a_um", "a_true_um", "a_measured_um")):
        e = series[mkey][lab] - series[tkey][lab]
        e = e[np.isfinite(e)]
        out[f"{name}_rms_error"] = float(np.sqrt(np.mean(e ** 2))) if len(e) else math.nan
        out[f"{name}_max_error"] = float(np.max(np.abs(e))) if len(e) else math.nan
    # nu and a as the experiment takes them: during the zero-flow equilibration (paper, Methods),
    # where the vesicle is axisymmetric and the solid-of-revolution reconstruction holds
    eq = series["t_s"] < 0
    for name, tkey, mkey in (("nu", "nu_true", "nu_measured"), ("a_um", "a_true_um", "a_measured_um")):
        e = series[mkey][eq] - series[tkey][eq]
        e = e[np.isfinite(e)]
        out[f"{name}_equilibration_rms_error"] = float(np.sqrt(np.mean(e ** 2))) if len(e) else math.nan
    out["frames_measured_fraction"] = float(np.mean(np.isfinite(series["D_measured"][lab]))) if lab.any() else 0.0
    out["D_true_max"] = float(np.nanmax(series["D_true"][lab])) if lab.any() else math.nan
    out["D_true_min"] = float(np.nanmin(series["D_true"][lab])) if lab.any() else math.nan
    return out


def _trap_config(scene: Scene):
    from .trap import TrapConfig
    c = scene.controller
    kw: dict[str, Any] = dict(
        period_s=scene.period_s, eps0_per_s=scene.eps0_per_s, cycles=scene.protocol.cycles,
        radius_um=scene.vesicle.radius_um, controller=c.type, regulators=scene.device.regulators,
        centroid_noise_um=scene.effects.centroid_noise_um, seed=scene.output.seed,
        control_period_s=c.period_s, settle_s=scene.protocol.equilibration_s,
        pressure_noise_pa=scene.device.pressure_noise_pa, brownian=scene.effects.brownian,
        viscosity_pa_s=scene.fluid.viscosity_pa_s,
        initial_position_um=(scene.vesicle.x0_um, scene.vesicle.y0_um))
    if c.type == "mpc" and c.settings:
        from .control.mpc import MPCConfig
        kw["mpc"] = MPCConfig(**c.settings)
    elif c.type == "pi" and c.settings:
        from .control.pi import PIConfig
        kw["pi"] = PIConfig(**c.settings)
    try:
        return TrapConfig(**kw)
    except TypeError as exc:
        raise ValueError(f"controller.settings: {exc}") from None


def run_experiment(scene: Scene, out: str | Path | None = None, progress: bool = False) -> ExperimentResult:
    """Run the closed-loop virtual experiment of ``scene``; write ``out`` (HDF5) as it goes."""
    from .trap import run_trap

    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a stokestrap.Scene, got {type(scene).__name__}")
    timer = ComponentTimer()
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    cfg = _trap_config(scene)
    vesicle = build_vesicle(scene)
    measurement = SceneMeasurement(scene, timer)
    timer.add("setup", time.perf_counter() - t0)
    writer = ExperimentWriter(out, scene) if out is not None else None
    rows: list[dict[str, Any]] = []
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=int(round(scene.duration_s / cfg.control_period_s)), desc=scene.name, unit="step")

    def on_step(step) -> None:
        last = measurement.last
        row = dict(vars(step))
        row.update(D_true=last["true"]["D"], nu_true=last["true"]["nu"], a_true_um=last["true"]["a_um"],
                   D_measured=last["measured"]["D"], nu_measured=last["measured"]["nu"],
                   a_measured_um=last["measured"]["a_um"])
        rows.append(row)
        if writer is not None:
            writer.append(row)
        if bar is not None:
            bar.update(1)
            if len(rows) % 20 == 0:
                bar.set_postfix_str(f"t={row['t_s']:.2f}s D={row['D_true']:.3f} "
                                    f"err={np.hypot(*row['position_um']):.3f}um")

    try:
        trap = run_trap(config=cfg, vesicle=vesicle, measure=measurement, on_step=on_step)
    finally:
        if bar is not None:
            bar.close()
    total = time.perf_counter() - t_all
    series = {k: np.array([r.get(k, np.nan) for r in rows], dtype=float) for k in SERIES}
    metrics = dict(trap.metrics)
    metrics.update(_d_metrics(series))
    metrics["wall_s"] = total
    metrics["simulated_s"] = scene.duration_s
    metrics["realtime_factor"] = scene.duration_s / total
    timings = dict(timer.seconds)
    timings["controller"] = float(np.nansum(trap.solve_ms)) / MS_PER_S
    timings["loop_and_device"] = max(total - sum(timings.values()), 0.0)
    timings["total"] = total
    effects = dict(scene.needs())
    effects["vesicle_model"] = scene.vesicle.model
    effects["bi_solver_loaded"] = "bisolver.dynamics.stepper" in sys.modules
    effects["renderer_loaded"] = "stokestrap.camera.render" in sys.modules
    effects["frames_rendered"] = measurement.k if measurement.camera is not None else 0
    result = ExperimentResult(scene, series, metrics, effects, timings, trap=trap,
                              path=None if out is None else Path(out))
    if writer is not None:
        writer.finish({"metrics": metrics, "effects": effects, "timings_s": timings}, measurement.frames)
        writer.close()
    return result
