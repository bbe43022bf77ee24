"""The record of a virtual experiment: one ExperimentRow per control period, written to HDF5 as
the run goes (flushed every 10 rows, so a killed run keeps what it wrote).

File layout: one root dataset per ExperimentRow field (``SERIES``: name -> width, float64,
(n,) or (n, width)), root attributes ``scene`` (JSON), ``package_version``, ``n_rows`` (rows
complete), and at the end ``metrics``, ``effects``, ``timings_s`` (JSON) and an optional
``frames`` dataset (n_frames, H, W); a run that stopped early (numerical failure, Ctrl-C,
SIGTERM) has instead the attribute ``stopped`` (why) and its ``n_rows`` complete rows. Every
dataset's axes carry netCDF-4 dimension scales (``t_s``; ``xy`` = x, y; ``port`` = left, right,
bottom, top; ``frame``, ``row``, ``col``) and ``units``, so ``xarray.open_dataset(path,
engine="h5netcdf")`` gives a labelled dataset.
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

PORTS = ("left", "right", "bottom", "top")
COORDS: dict[str, tuple[str, ...]] = {"xy": ("x", "y"), "port": PORTS}
DIMS: dict[str, tuple[str, ...]] = {name: (("xy",) if w == 2 else ("port",)) for name, w in SERIES.items() if w > 1}
"""Trailing dimension of each (n, width) series: xy (x, y in the lab frame, um) or port (the four pressures)."""

LONG_NAMES: dict[str, str] = {
    "t_s": "start of the control period (t < 0: equilibration)", "position_um": "true vesicle centre",
    "measured_um": "centre the sensor measured (NaN: missed frame)", "estimate_um": "Kalman estimate of the centre",
    "command_pa": "commanded reservoir pressures", "pressure_pa": "realised pressures at the period's end",
    "eps_x_per_s": "realised strain rate du/dx at the period's end", "eps_ref_per_s": "LAOE reference strain rate",
    "D_true": "deformation of the model vesicle", "D_measured": "deformation measured from the frame",
    "nu_true": "reduced volume of the model vesicle", "nu_measured": "reduced volume measured from the frame",
    "a_true_um": "equivalent radius of the model vesicle", "a_measured_um": "equivalent radius measured",
    "solve_ms": "controller time for the period",
}


def units_of(name: str) -> str:
    """The unit a series name carries in its suffix (SI names: _um, _pa, _per_s, _ms, _s; "1" none)."""
    for suffix, unit in (("_per_s", "1/s"), ("_um", "um"), ("_pa", "Pa"), ("_ms", "ms"), ("_s", "s")):
        if name.endswith(suffix):
            return unit
    return "1"


SERIES_ATTRS: dict[str, dict[str, str]] = {name: {"units": units_of(name), "long_name": LONG_NAMES.get(name, name)}
                                           for name in SERIES}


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
        self.table.label("t_s", DIMS, COORDS, SERIES_ATTRS)   # named dimensions and units (xarray)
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
        """Write the closing attributes (numbers and strings as they are, the rest as JSON) and
        frames (whole: a Ctrl-C waits, ``bisolver.files.uninterrupted``)."""
        from bisolver import files
        with files.uninterrupted():
            self.table.set_attributes(attrs)
            if frames:
                self.h.create_dataset("frames", data=np.asarray(frames), compression="gzip", compression_opts=1)
                files.label_axes(self.h, "frames", ("frame", "row", "col"), None,
                                 {"units": "ADU", "long_name": "rendered camera frames, in the order taken"})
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


def series_dataframe(series: dict[str, np.ndarray]) -> Any:
    """The record as a ``pandas.DataFrame`` indexed by t_s, one column per scalar series and one
    per component of the others (``position_x_um``, ``command_left_pa``, ...); ``df.attrs["units"]``
    names each column's unit."""
    import pandas as pd
    cols: dict[str, np.ndarray] = {}
    units: dict[str, str] = {"t_s": "s"}
    for name, width in SERIES.items():
        if name == "t_s":
            continue
        values = np.asarray(series[name], dtype=float)
        if width == 1:
            cols[name] = values
            units[name] = units_of(name)
            continue
        suffix = next((x for x in ("_um", "_pa") if name.endswith(x)), "")
        stem, unit = name[: len(name) - len(suffix)], suffix
        for k, label in enumerate(COORDS[DIMS[name][0]]):
            cols[f"{stem}_{label}{unit}"] = values[:, k]
            units[f"{stem}_{label}{unit}"] = units_of(name)
    df = pd.DataFrame(cols, index=pd.Index(np.asarray(series["t_s"], dtype=float), name="t_s"))
    df.attrs["units"] = units
    return df


def series_dataset(series: dict[str, np.ndarray], attrs: dict[str, Any] | None = None) -> Any:
    """The record as an ``xarray.Dataset`` on t_s (xy and port as labelled dimensions), with units."""
    import xarray as xr
    data = {}
    for name, width in SERIES.items():
        if name == "t_s":
            continue
        dims = ("t_s",) + (DIMS[name] if width > 1 else ())
        data[name] = (dims, np.asarray(series[name], dtype=float), dict(SERIES_ATTRS[name]))
    coords = {"t_s": ("t_s", np.asarray(series["t_s"], dtype=float), dict(SERIES_ATTRS["t_s"])),
              **{k: list(v) for k, v in COORDS.items()}}
    return xr.Dataset(data, coords=coords, attrs=dict(attrs or {}))
