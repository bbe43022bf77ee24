"""run_experiment: one closed-loop virtual LAOE experiment of a Scene, and its ExperimentResult.

The loop is trap.run_trap with the scene's components (experiment.build): every control period
the SceneSensor syncs the shape and senses the centre, the estimator, controller, regulators and
cross-slot act, the vesicle advances; each period's TrapStep and sensed shape become an
ExperimentRow, appended to the HDF5 record as it happens when ``out`` is given.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..constants import MS_PER_S
from ..scene import Scene, particle_label
from .build import build_components
from .metrics import ComponentTimer, shape_error_metrics, simulated_effects
from .recording import SERIES, ExperimentRow, ExperimentWriter, series_dataframe, series_dataset, stack_rows


@dataclass
class ExperimentResult:
    """What a virtual experiment produced: series (SERIES name -> array per control period),
    metrics (the trap's plus the shape errors, wall time and real-time factor), effects
    simulated, wall seconds per component, and the TrapResult."""

    scene: Scene
    series: dict[str, np.ndarray]
    metrics: dict[str, Any]
    effects: dict[str, Any]
    timings_s: dict[str, float]
    trap: Any = None
    path: Path | None = None

    def __repr__(self) -> str:
        m = self.metrics
        n = len(self.series.get("t_s", ()))
        trapped = "trapped" if m.get("trapped") else "ESCAPED"
        d = m.get("D_rms_error", float("nan"))
        d_txt = f", D RMS error {d:.4f}" if np.isfinite(d) else ""
        return (f"ExperimentResult({self.scene.name!r}: {particle_label(self.scene.vesicle.model)}, {n} control periods, "
                f"{trapped}, RMS position error {m.get('rms_position_error_um', float('nan')):.3f} um{d_txt}, "
                f"{m.get('simulated_s', float('nan')):.3g} s simulated in {m.get('wall_s', float('nan')):.3g} s"
                + (f"; {self.path}" if self.path is not None else "") + ")")

    def to_dataframe(self):
        """One row per control period, indexed by t_s: every series, the (n, 2) and (n, 4) ones
        as a column per component (position_x_um, ..., command_left_pa, ...); units in
        ``df.attrs["units"]``."""
        df = series_dataframe(self.series)
        df.attrs["scene"] = self.scene.name
        return df

    def to_xarray(self):
        """The record as a labelled ``xarray.Dataset`` (dimensions t_s, xy, port; units), with the
        metrics as attributes. Needs xarray (``pip install stokestrap[xarray]``)."""
        attrs = {"scene": self.scene.name}
        attrs.update({k: (int(v) if isinstance(v, bool) else v) for k, v in self.metrics.items()
                      if isinstance(v, (int, float, str, bool))})
        return series_dataset(self.series, attrs)

    def to_hdf5(self, path: str | Path) -> Path:
        """Write (or copy) the full record to ``path``."""
        w = ExperimentWriter(path, self.scene)
        for i in range(len(self.series["t_s"])):
            w.append(ExperimentRow(**{name: self.series[name][i] for name in SERIES}))
        w.finish({"metrics": self.metrics, "effects": self.effects, "timings_s": self.timings_s})
        w.close()
        return Path(path)


def run_experiment(scene: Scene, out: str | Path | None = None, progress: bool = False) -> ExperimentResult:
    """Run the closed-loop virtual experiment of ``scene``; write ``out`` (HDF5) as it goes."""
    from ..trap import run_trap

    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a stokestrap.Scene, got {type(scene).__name__}")
    timer = ComponentTimer()
    t_all = time.perf_counter()
    t0 = time.perf_counter()
    parts = build_components(scene, timer)
    sensor = parts.sensor
    timer.add("setup", time.perf_counter() - t0)
    writer = ExperimentWriter(out, scene) if out is not None else None
    rows: list[ExperimentRow] = []
    bar = None
    if progress:
        from tqdm.auto import tqdm
        bar = tqdm(total=int(round(scene.duration_s / parts.trap_config.control_period_s)), desc=scene.name,
                   unit="step")

    def on_step(step) -> None:
        row = ExperimentRow.of(step, sensor.true_shape, sensor.measured_shape)
        rows.append(row)
        if writer is not None:
            writer.append(row)
        if bar is not None:
            bar.update(1)
            if len(rows) % 20 == 0:
                bar.set_postfix_str(f"t={row.t_s:.2f}s D={row.D_true:.3f} err={np.hypot(*row.position_um):.3f}um")

    try:
        trap = run_trap(config=parts.trap_config, crossslot=parts.crossslot, vesicle=parts.vesicle, measure=sensor,
                        on_step=on_step)
    except BaseException as exc:
        # a numerical failure (bisolver.SimulationError), Ctrl-C or SIGTERM: the record keeps every
        # complete control period (n_rows) and says why it ends there
        if writer is not None:
            try:
                writer.stopped({"KeyboardInterrupt": "interrupted (Ctrl-C)", "Terminated": "terminated (SIGTERM)"}.get(
                    type(exc).__name__, f"{type(exc).__name__}: {exc}"))
            finally:
                writer.close()
        raise
    finally:
        if bar is not None:
            bar.close()
    total = time.perf_counter() - t_all
    series = stack_rows(rows)
    metrics = dict(trap.metrics)
    metrics.update(shape_error_metrics(series))
    metrics["wall_s"] = total
    metrics["simulated_s"] = scene.duration_s
    metrics["realtime_factor"] = scene.duration_s / total
    timings = dict(timer.seconds)
    timings["controller"] = float(np.nansum(trap.solve_ms)) / MS_PER_S
    timings["loop_and_device"] = max(total - sum(timings.values()), 0.0)
    timings["total"] = total
    effects = simulated_effects(scene, sensor.frames_rendered)
    result = ExperimentResult(scene, series, metrics, effects, timings, trap=trap,
                              path=None if out is None else Path(out))
    if writer is not None:
        writer.finish({"metrics": metrics, "effects": effects, "timings_s": timings}, sensor.frames)
        writer.close()
    return result
