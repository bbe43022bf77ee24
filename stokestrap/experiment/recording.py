"""The record of a virtual experiment: one ExperimentRow per control period, written to HDF5 as
the run goes (flushed every 10 rows, so a killed run keeps what it wrote).

File layout: one root dataset per ExperimentRow field (``SERIES``: name -> width, float64,
(n,) or (n, width)), root attributes ``scene`` (JSON), ``package_version``, ``n_rows`` (rows
complete), and at the end ``metrics``, ``effects``, ``timings_s`` (JSON) and an optional
``frames`` dataset (n_frames, H, W); a run that stopped early (numerical failure, Ctrl-C,
SIGTERM) has instead the attribute ``stopped`` (why) and its ``n_rows`` complete rows.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..scene import Scene
from .sensing import ShapeDescriptors

if TYPE_CHECKING:
    from ..trap import TrapStep


def _columns(width: int) -> Any:
    """A field recorded as an (n, width) dataset (the others are (n,))."""
    return field(metadata={"width": width})


@dataclass(frozen=True, eq=False)
class ExperimentRow:
    """One control period: the trap's TrapStep, and the vesicle shape, true and measured (NaN: no frame)."""

    t_s: float
    position_um: np.ndarray = _columns(2)
    measured_um: np.ndarray = _columns(2)
    estimate_um: np.ndarray = _columns(2)
    command_pa: np.ndarray = _columns(4)
    pressure_pa: np.ndarray = _columns(4)
    eps_x_per_s: float
    eps_ref_per_s: float
    D_true: float
    D_measured: float
    nu_true: float
    nu_measured: float
    a_true_um: float
    a_measured_um: float
    solve_ms: float

    @classmethod
    def of(cls, step: TrapStep, true: ShapeDescriptors, measured: ShapeDescriptors) -> "ExperimentRow":
        """The row of a trap.TrapStep and the shape sensed in its period."""
        return cls(t_s=step.t_s, position_um=step.position_um, measured_um=step.measured_um,
                   estimate_um=step.estimate_um, command_pa=step.command_pa, pressure_pa=step.pressure_pa,
                   eps_x_per_s=step.eps_x_per_s, eps_ref_per_s=step.eps_ref_per_s, solve_ms=step.solve_ms,
                   D_true=true.D, nu_true=true.nu, a_true_um=true.a_um,
                   D_measured=measured.D, nu_measured=measured.nu, a_measured_um=measured.a_um)


SERIES: dict[str, int] = {f.name: f.metadata.get("width", 1) for f in fields(ExperimentRow)}
"""Series name -> width (1: scalar) of the record, in file order."""


def stack_rows(rows: list[ExperimentRow]) -> dict[str, np.ndarray]:
    """The record as arrays: SERIES name -> (n,) or (n, width) float64."""
    return {name: np.array([getattr(r, name) for r in rows], dtype=float) for name in SERIES}


class ExperimentWriter:
    """Appends one ExperimentRow per control period to an HDF5 file (a ``bisolver.files.HDF5Table``:
    one writer at a time, flushed every 10 rows, so a killed run keeps what it wrote)."""

    def __init__(self, path: str | Path, scene: Scene) -> None:
        from bisolver import files
        from .. import __version__
        self.path = Path(path)
        columns = {name: (() if w == 1 else (w,)) for name, w in SERIES.items()}
        self.table = files.HDF5Table(self.path, columns, "w", version=__version__, flush_every=10)
        self.h = self.table.h
        self.table.set_attributes({"scene": json.dumps(scene.to_dict())})
        self.table.flush()

    @property
    def n(self) -> int:
        """Rows written."""
        return self.table.n

    def append(self, row: ExperimentRow) -> None:
        self.table.append({name: getattr(row, name) for name in SERIES})

    def finish(self, attrs: dict[str, Any], frames: list | None = None) -> None:
        """Write the closing attributes (numbers and strings as they are, the rest as JSON) and frames."""
        self.table.set_attributes(attrs)
        if frames:
            self.h.create_dataset("frames", data=np.asarray(frames), compression="gzip", compression_opts=1)
        self.table.flush()

    def stopped(self, reason: str) -> None:
        """Mark a record that ends early (attribute ``stopped``: why; the rows before are complete)."""
        self.table.set_attributes({"stopped": reason[:500]})
        self.table.flush()

    def close(self) -> None:
        self.table.close()


def read_experiment(path: str | Path) -> dict[str, np.ndarray]:
    """The time series of an experiment file (partial files included) as a dict of arrays, plus
    ``attrs`` (the file's attributes)."""
    import h5py
    with h5py.File(path, "r") as h:
        n = int(h.attrs.get("n_rows", len(h["t_s"])))
        out = {k: h[k][:n] for k in SERIES if k in h}
        out["attrs"] = dict(h.attrs)
    return out
