"""Trajectory of a simulated vesicle: time series, stresslet, shape snapshots, HDF5 I/O.

HDF5 layout (CONTRACT.md): root datasets ``t, D, lx, ly, lz, area, volume, Ca_x, N1, N2`` (n,)
and ``S`` (n, 3, 3); group ``shapes/`` with ``t`` (k,), ``vertices`` (k, N, 3), ``faces`` (M, 3);
root attributes ``nu, Ca, De, lam, level`` and every solver setting, plus the package version.
The axes carry netCDF-4 dimension scales and units (``labels``), so xarray opens the file with
named dimensions (``xarray.open_dataset(path, engine="h5netcdf")``). ``TrajectoryWriter``
appends and flushes row by row, so a run that dies keeps what it wrote;
a ``checkpoint/`` group holds the latest full state for ``--resume``; one writer at a time
(``bisolver.files``: a second one is refused before it touches the file).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..surface import geometry
from ..surface.extents import surface_lengths

SERIES = ("t", "D", "lx", "ly", "lz", "area", "volume", "Ca_x", "N1", "N2")


def _row(t: float, vertices: np.ndarray, faces: np.ndarray, S: np.ndarray, Ca_x: float) -> dict[str, Any]:
    """One row of the time series from a shape and its stresslet coefficient S (3, 3)."""
    S = np.asarray(S, dtype=float).reshape(3, 3)
    lx, ly, lz = surface_lengths(vertices, faces)
    return {
        "t": float(t), "D": (lx - ly) / (lx + ly), "lx": lx, "ly": ly, "lz": lz,
        "area": geometry.total_area(vertices, faces), "volume": geometry.enclosed_volume(vertices, faces),
        "Ca_x": float(Ca_x), "N1": float(S[0, 0] - S[1, 1]), "N2": float(S[1, 1] - S[2, 2]), "S": S,
    }


@dataclass
class Trajectory:
    """Time series of a vesicle run (solver units). Build with ``append``; read the arrays."""

    attrs: dict[str, Any] = field(default_factory=dict)
    faces: np.ndarray | None = None
    rows: list[dict[str, Any]] = field(default_factory=list)
    shape_t: list[float] = field(default_factory=list)
    shape_vertices: list[np.ndarray] = field(default_factory=list)
    final_vertices: np.ndarray | None = None

    @classmethod
    def empty(cls, attrs: dict[str, Any] | None = None, faces: np.ndarray | None = None) -> "Trajectory":
        return cls(attrs=dict(attrs or {}), faces=None if faces is None else np.asarray(faces))

    def append(self, t: float, vesicle: Any = None, S: np.ndarray | None = None, Ca_x: float = 0.0,
               vertices: np.ndarray | None = None) -> dict[str, Any]:
        """Add the state at time t (a Vesicle, or raw ``vertices`` with ``self.faces``)."""
        v, f = self._shape(vesicle, vertices)
        row = _row(t, v, f, np.zeros((3, 3)) if S is None else S, Ca_x)
        self.rows.append(row)
        self.final_vertices = np.array(v, dtype=float)
        return row

    def add_shape(self, t: float, vertices: np.ndarray) -> None:
        """Keep a snapshot of the vertex positions at time t."""
        self.shape_t.append(float(t))
        self.shape_vertices.append(np.array(vertices, dtype=float))

    def _shape(self, vesicle: Any, vertices: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        if vesicle is not None:
            if self.faces is None:
                self.faces = np.asarray(vesicle.faces)
            return np.asarray(vesicle.vertices), np.asarray(vesicle.faces)
        if vertices is None or self.faces is None:
            raise ValueError("append needs a vesicle, or vertices together with Trajectory.faces")
        return np.asarray(vertices), self.faces

    def __len__(self) -> int:
        return len(self.rows)

    def _series(self, name: str) -> np.ndarray:
        return np.array([r[name] for r in self.rows], dtype=float)

    t = property(lambda self: self._series("t"), doc="time (units of mu_out a^3 / kappa)")
    D = property(lambda self: self._series("D"), doc="deformation (lx - ly) / (lx + ly)")
    lx = property(lambda self: self._series("lx"), doc="extent along x (units of a)")
    ly = property(lambda self: self._series("ly"), doc="extent along y")
    lz = property(lambda self: self._series("lz"), doc="extent along z")
    area = property(lambda self: self._series("area"), doc="surface area (4 pi initially)")
    volume = property(lambda self: self._series("volume"), doc="enclosed volume")
    Ca_x = property(lambda self: self._series("Ca_x"), doc="instantaneous x strain rate")
    N1 = property(lambda self: self._series("N1"), doc="S_xx - S_yy")
    N2 = property(lambda self: self._series("N2"), doc="S_yy - S_zz")

    @property
    def S(self) -> np.ndarray:
        """Stresslet coefficient S_ij = S~_ij / (Ca V), (n, 3, 3)."""
        return np.array([r["S"] for r in self.rows], dtype=float).reshape(-1, 3, 3)

    @property
    def final(self):
        """The vesicle at the last recorded time."""
        from ..surface.vesicle import Vesicle  # surface layer; imported only when asked for
        if self.final_vertices is None or self.faces is None:
            raise ValueError("empty trajectory has no final shape")
        return Vesicle(vertices=self.final_vertices.copy(), faces=np.asarray(self.faces).copy())

    def __repr__(self) -> str:
        a = self.attrs
        span = f"t = {self.rows[0]['t']:.4g}..{self.rows[-1]['t']:.4g}" if self.rows else "empty"
        phys = ", ".join(f"{k}={a[k]:.4g}" if isinstance(a[k], float) else f"{k}={a[k]}"
                         for k in ("nu", "Ca", "De", "lam", "level") if k in a)
        return (f"Trajectory({len(self.rows)} rows, {span}, {len(self.shape_t)} snapshots"
                + (f"; {phys}" if phys else "") + ")")

    def to_xarray(self):
        """The run as a labelled ``xarray.Dataset`` (dimension t; S on t, i, j; snapshots on
        t_shape, vertex, xyz; units as attributes). Needs xarray (``pip install stokestrap[xarray]``)."""
        from .labels import trajectory_dataset
        return trajectory_dataset(self)

    def to_dataframe(self):
        """The series as a ``pandas.DataFrame`` indexed by t (S as nine columns S_xx..S_zz)."""
        from .labels import trajectory_dataframe
        return trajectory_dataframe(self)

    def drift(self) -> tuple[float, float]:
        """Largest relative area and volume change from the first row."""
        a, v = self.area, self.volume
        return float(np.max(np.abs(a / a[0] - 1))), float(np.max(np.abs(v / v[0] - 1)))

    # -- HDF5 ---------------------------------------------------------------------------------
    def to_hdf5(self, path: str | Path) -> None:
        """Write the whole trajectory (contract layout)."""
        with TrajectoryWriter(path, self.attrs, self.faces, mode="w") as w:
            for r in self.rows:
                w._append_row(r)
            for t, v in zip(self.shape_t, self.shape_vertices):
                w.add_shape(t, v)
            if self.final_vertices is not None:
                w.write_final(self.final_vertices)

    @classmethod
    def from_hdf5(cls, path: str | Path) -> "Trajectory":
        """Read a trajectory written by ``to_hdf5`` or ``TrajectoryWriter`` (even a partial one)."""
        import h5py
        with h5py.File(path, "r") as h:
            attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in h.attrs.items()}
            n = int(h.attrs.get("n_rows", len(h["t"])))
            cols = {k: h[k][:n] for k in SERIES}
            S = h["S"][:n]
            faces = h["shapes/faces"][:] if "shapes/faces" in h else None
            traj = cls.empty(attrs, faces)
            for i in range(n):
                r = {k: float(cols[k][i]) for k in SERIES}
                r["S"] = S[i]
                traj.rows.append(r)
            if "shapes/t" in h:
                k = int(h["shapes"].attrs.get("n_shapes", len(h["shapes/t"])))
                traj.shape_t = [float(x) for x in h["shapes/t"][:k]]
                traj.shape_vertices = list(h["shapes/vertices"][:k])
            if "final/vertices" in h:
                traj.final_vertices = h["final/vertices"][:]
            elif traj.shape_vertices:
                traj.final_vertices = np.array(traj.shape_vertices[-1])
        return traj


class TrajectoryWriter:
    """Append-only HDF5 writer with the contract layout (a ``bisolver.files.HDF5Table`` of the
    SERIES and S, plus shapes/ and checkpoint/); flushes after every row.

    ``mode="w"`` starts a new file; ``mode="a"`` continues one (``simulate(resume=True)``).
    """

    def __init__(self, path: str | Path, attrs: dict[str, Any] | None = None, faces: np.ndarray | None = None,
                 mode: str = "w") -> None:
        from .. import __version__
        from ..files import HDF5Table
        self.path = Path(path)
        columns: dict[str, tuple[int, ...]] = {k: () for k in SERIES}
        columns["S"] = (3, 3)
        self.table = HDF5Table(self.path, columns, mode, version=__version__)   # refuses a file another process writes
        self.h = h = self.table.h
        if "shapes" not in h:
            h.require_group("shapes").attrs["n_shapes"] = 0
        self.table.set_attributes(attrs or {})
        if faces is not None and "shapes/faces" not in h:
            h["shapes"].create_dataset("faces", data=np.asarray(faces, dtype=np.int64))
        from .labels import COORDS, SERIES_ATTRS, SERIES_DIMS, label_shapes
        self.table.label("t", SERIES_DIMS, COORDS, SERIES_ATTRS)   # named dimensions and units (xarray)
        label_shapes(h["shapes"])
        h.flush()

    @property
    def n(self) -> int:
        """Rows written."""
        return self.table.n

    def append(self, t: float, vesicle: Any = None, S: np.ndarray | None = None, Ca_x: float = 0.0,
               vertices: np.ndarray | None = None) -> dict[str, Any]:
        """Write one row (same arguments as ``Trajectory.append``) and flush."""
        if vesicle is not None:
            v, f = np.asarray(vesicle.vertices), np.asarray(vesicle.faces)
        else:
            if vertices is None or "shapes/faces" not in self.h:
                raise ValueError("append needs a vesicle, or vertices with faces given to the writer")
            v, f = np.asarray(vertices), self.h["shapes/faces"][:]
        if "shapes/faces" not in self.h:
            self.h["shapes"].create_dataset("faces", data=f.astype(np.int64))
        row = _row(t, v, f, np.zeros((3, 3)) if S is None else S, Ca_x)
        self._append_row(row)
        return row

    def _append_row(self, row: dict[str, Any]) -> None:
        self.table.append(row)

    def add_shape(self, t: float, vertices: np.ndarray) -> None:
        """Append a shape snapshot (shapes/t, shapes/vertices) and flush."""
        g = self.h["shapes"]
        v = np.asarray(vertices, dtype=float)
        if "vertices" not in g:
            g.create_dataset("t", shape=(0,), maxshape=(None,), dtype="f8")
            g.create_dataset("vertices", shape=(0,) + v.shape, maxshape=(None,) + v.shape, dtype="f8",
                             chunks=(1,) + v.shape)
        k = int(g.attrs.get("n_shapes", 0))
        g["t"].resize((k + 1,))
        g["t"][k] = t
        g["vertices"].resize((k + 1,) + v.shape)
        g["vertices"][k] = v
        g.attrs["n_shapes"] = k + 1
        if k == 0:
            from .labels import label_shapes
            label_shapes(g)
        self.h.flush()

    def write_final(self, vertices: np.ndarray) -> None:
        """Store the last shape (final/vertices)."""
        g = self.h.require_group("final")
        if "vertices" in g:
            del g["vertices"]
        g.create_dataset("vertices", data=np.asarray(vertices, dtype=float))
        self.h.flush()

    def write_checkpoint(self, t: float, vertices: np.ndarray, **state: Any) -> None:
        """Replace ``checkpoint/``: time, vertices and any arrays or numbers needed to resume."""
        if "checkpoint" in self.h:
            del self.h["checkpoint"]
        g = self.h.create_group("checkpoint")
        g.attrs["t"] = float(t)
        g.attrs["n_rows"] = self.n
        g.attrs["n_shapes"] = int(self.h["shapes"].attrs.get("n_shapes", 0))
        g.create_dataset("vertices", data=np.asarray(vertices, dtype=float))
        for k, v in state.items():
            if np.ndim(v) == 0:
                g.attrs[k] = v
            else:
                g.create_dataset(k, data=np.asarray(v))
        self.h.flush()

    def truncate(self, n_rows: int, n_shapes: int | None = None) -> None:
        """Drop rows (and snapshots) after ``n_rows`` (e.g. those written after the last checkpoint)."""
        self.table.truncate(n_rows)
        g = self.h["shapes"]
        if n_shapes is not None and "vertices" in g:
            g["t"].resize((n_shapes,))
            g["vertices"].resize((n_shapes,) + g["vertices"].shape[1:])
            g.attrs["n_shapes"] = n_shapes
        self.h.flush()

    def close(self) -> None:
        self.table.close()

    def __enter__(self) -> "TrajectoryWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def checkpoint_of(h: Any) -> dict[str, Any] | None:
    """The ``checkpoint/`` group of an open run file as a dict (None when there is none)."""
    if "checkpoint" not in h:
        return None
    g = h["checkpoint"]
    out: dict[str, Any] = {k: (v.item() if hasattr(v, "item") else v) for k, v in g.attrs.items()}
    for k in g:
        out[k] = g[k][:]
    return out


def read_checkpoint(path: str | Path) -> dict[str, Any] | None:
    """The ``checkpoint/`` group of a run file as a dict (None when there is none)."""
    import h5py
    with h5py.File(path, "r") as h:
        return checkpoint_of(h)
