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

from ..files import uninterrupted
from ..surface import geometry
from ..surface.asymmetry import end_asymmetry
from ..surface.extents import surface_lengths

SERIES = ("t", "D", "lx", "ly", "lz", "area", "volume", "Ca_x", "N1", "N2", "asymmetry", "step_area_change",
          "step_volume_change", "min_angle_deg")
REMESH_FIELDS = ("t", "n_before", "n_after", "min_angle_deg", "min_angle_before_deg", "area_correction",
                 "volume_correction", "splits", "collapses", "flips", "seconds", "capped")
REMESH_INT_FIELDS = ("n_before", "n_after", "splits", "collapses", "flips", "capped")


def _row(t: float, vertices: np.ndarray, faces: np.ndarray, S: np.ndarray, Ca_x: float,
         step_change: tuple[float, float] | None = None) -> dict[str, Any]:
    """One row of the time series from a shape and its stresslet coefficient S (3, 3);
    ``step_change``: the relative area and volume change, before the projection, of the step
    whose evaluation the row holds (``step_loop.StepResult``; NaN for the final row)."""
    dA, dV = (np.nan, np.nan) if step_change is None else step_change
    S = np.asarray(S, dtype=float).reshape(3, 3)
    lx, ly, lz = surface_lengths(vertices, faces)
    return {
        "t": float(t), "D": (lx - ly) / (lx + ly), "lx": lx, "ly": ly, "lz": lz,
        "area": geometry.total_area(vertices, faces), "volume": geometry.enclosed_volume(vertices, faces),
        "Ca_x": float(Ca_x), "N1": float(S[0, 0] - S[1, 1]), "N2": float(S[1, 1] - S[2, 2]), "S": S,
        "asymmetry": end_asymmetry(vertices, faces),
        "step_area_change": float(dA), "step_volume_change": float(dV),
        "min_angle_deg": geometry.min_angle_deg(vertices, faces),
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
    shape_faces: list[np.ndarray | None] = field(default_factory=list)   # per snapshot (None: ``faces``)
    final_faces: np.ndarray | None = None      # the last mesh's triangles (None: ``faces``)
    remesh_events: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def empty(cls, attrs: dict[str, Any] | None = None, faces: np.ndarray | None = None) -> "Trajectory":
        return cls(attrs=dict(attrs or {}), faces=None if faces is None else np.asarray(faces))

    def append(self, t: float, vesicle: Any = None, S: np.ndarray | None = None, Ca_x: float = 0.0,
               vertices: np.ndarray | None = None, step_change: tuple[float, float] | None = None) -> dict[str, Any]:
        """Add the state at time t (a Vesicle, or raw ``vertices`` with ``self.faces``);
        ``step_change``: the step's relative area and volume change before projection."""
        v, f = self._shape(vesicle, vertices)
        row = _row(t, v, f, np.zeros((3, 3)) if S is None else S, Ca_x, step_change)
        self.rows.append(row)
        self.final_vertices = np.array(v, dtype=float)
        self.final_faces = None if self.faces is not None and f is self.faces else np.asarray(f)
        return row

    def add_shape(self, t: float, vertices: np.ndarray, faces: np.ndarray | None = None) -> None:
        """Keep a snapshot of the vertex positions at time t (and its triangles, if the mesh changed)."""
        self.shape_t.append(float(t))
        self.shape_vertices.append(np.array(vertices, dtype=float))
        self.shape_faces.append(None if faces is None else np.asarray(faces))

    def add_remesh(self, event: dict[str, Any]) -> None:
        """Record a remesh (``dynamics.remeshing.RemeshEvent`` fields)."""
        self.remesh_events.append(dict(event))

    @property
    def remesh(self):
        """The remeshes of the run: a pandas.DataFrame with t, n_before, n_after, min_angle_deg
        (after), min_angle_before_deg, area_correction, volume_correction, splits, collapses,
        flips, seconds, capped (1 where max_vertices stopped the refinement; empty without remeshing)."""
        import pandas as pd
        return pd.DataFrame(self.remesh_events, columns=list(REMESH_FIELDS))

    def _ade(self):
        """The run's area-difference elasticity (from its ade_* attributes), or None."""
        if "ade_alpha" not in self.attrs:
            return None
        from ..surface.ade import ADE
        return ADE(float(self.attrs["ade_alpha"]), float(self.attrs["ade_delta_a0"]))

    def shape(self, k: int):
        """Snapshot k as a Vesicle (with the run's ADE, if it had one)."""
        from ..surface.vesicle import Vesicle
        f = self.shape_faces[k] if k < len(self.shape_faces) and self.shape_faces[k] is not None else self.faces
        return Vesicle(self.shape_vertices[k].copy(), np.asarray(f).copy(), self._ade())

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
    asymmetry = property(lambda self: self._series("asymmetry"),
                         doc="end-bulb asymmetry (V+ - V-)/(V+ + V-) along the long axis (surface.asymmetry)")
    step_area_change = property(lambda self: self._series("step_area_change"),
                                doc="relative area change of each step before the projection (NaN: no step)")
    step_volume_change = property(lambda self: self._series("step_volume_change"),
                                  doc="relative volume change of each step before the projection (NaN: no step)")
    min_angle_deg = property(lambda self: self._series("min_angle_deg"),
                             doc="smallest triangle angle of the row's mesh (degrees; NaN in files that predate it)")

    @property
    def S(self) -> np.ndarray:
        """Stresslet coefficient S_ij = S~_ij / (Ca V), (n, 3, 3)."""
        return np.array([r["S"] for r in self.rows], dtype=float).reshape(-1, 3, 3)

    @property
    def final(self):
        """The vesicle at the last recorded time (with the run's ADE, if it had one)."""
        from ..surface.vesicle import Vesicle  # surface layer; imported only when asked for
        f = self.final_faces if self.final_faces is not None else self.faces
        if self.final_vertices is None or f is None:
            raise ValueError("empty trajectory has no final shape")
        return Vesicle(vertices=self.final_vertices.copy(), faces=np.asarray(f).copy(), ade=self._ade())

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

    def step_conservation(self) -> tuple[float, float]:
        """Largest relative area and volume change any step left before the projection removed
        it (the solver's own conservation error per step; NaN when no step recorded it)."""
        out = []
        for x in (self.step_area_change, self.step_volume_change):
            x = np.abs(x[np.isfinite(x)])
            out.append(float(x.max()) if x.size else float("nan"))
        return out[0], out[1]

    # -- HDF5 ---------------------------------------------------------------------------------
    def to_hdf5(self, path: str | Path) -> None:
        """Write the whole trajectory (contract layout)."""
        variable = any(f is not None for f in self.shape_faces) or bool(self.remesh_events)
        with TrajectoryWriter(path, self.attrs, self.faces, mode="w", variable_mesh=variable) as w:
            for r in self.rows:
                w._append_row(r)
            faces = self.shape_faces + [None] * (len(self.shape_t) - len(self.shape_faces))
            for t, v, f in zip(self.shape_t, self.shape_vertices, faces):
                w.add_shape(t, v, f)
            for ev in self.remesh_events:
                w.add_remesh(ev)
            if self.final_vertices is not None:
                w.write_final(self.final_vertices, self.final_faces)

    @classmethod
    def from_hdf5(cls, path: str | Path) -> "Trajectory":
        """Read a trajectory written by ``to_hdf5`` or ``TrajectoryWriter`` (even a partial one)."""
        import h5py
        with h5py.File(path, "r") as h:
            attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in h.attrs.items()}
            n = int(h.attrs.get("n_rows", len(h["t"])))
            cols = {k: h[k][:n] if k in h else np.full(n, np.nan) for k in SERIES}   # (older files lack some)
            S = h["S"][:n]
            faces = h["shapes/faces"][:] if "shapes/faces" in h else None
            traj = cls.empty(attrs, faces)
            for i in range(n):
                r = {k: float(cols[k][i]) for k in SERIES}
                r["S"] = S[i]
                traj.rows.append(r)
            traj.shape_t, traj.shape_vertices, traj.shape_faces = read_shapes(h)
            if "final/vertices" in h:
                traj.final_vertices = h["final/vertices"][:]
                traj.final_faces = h["final/faces"][:] if "final/faces" in h else None
            elif traj.shape_vertices:
                traj.final_vertices = np.array(traj.shape_vertices[-1])
                traj.final_faces = traj.shape_faces[-1]
            if "remesh" in h:
                g = h["remesh"]
                m = int(g.attrs.get("n_events", 0))
                # a field the file predates: 0 for the counts (capped: not known, so not flagged), NaN otherwise
                cols = {k: g[k][:m] if k in g else np.full(m, 0 if k in REMESH_INT_FIELDS else np.nan)
                        for k in REMESH_FIELDS}
                traj.remesh_events = [{k: (int(c[i]) if k in REMESH_INT_FIELDS else float(c[i]))
                                       for k, c in cols.items()} for i in range(m)]
        return traj


class TrajectoryWriter:
    """Append-only HDF5 writer with the contract layout (a ``bisolver.files.HDF5Table`` of the
    SERIES and S, plus shapes/ and checkpoint/); flushes after every row.

    ``mode="w"`` starts a new file; ``mode="a"`` continues one (``simulate(resume=True)``).
    """

    def __init__(self, path: str | Path, attrs: dict[str, Any] | None = None, faces: np.ndarray | None = None,
                 mode: str = "w", variable_mesh: bool = False) -> None:
        from .. import __version__
        from ..files import HDF5Table
        self.path = Path(path)
        columns: dict[str, tuple[int, ...]] = {k: () for k in SERIES}
        columns["S"] = (3, 3)
        self.table = HDF5Table(self.path, columns, mode, version=__version__)   # refuses a file another process writes
        self.h = h = self.table.h
        if "shapes" not in h:
            g = h.require_group("shapes")
            g.attrs["n_shapes"] = 0
            if variable_mesh:   # one group per snapshot: the mesh changes (CONTRACT.md)
                g.attrs["layout"] = "groups"
        self.variable_mesh = h["shapes"].attrs.get("layout", "") == "groups"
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
               vertices: np.ndarray | None = None, step_change: tuple[float, float] | None = None) -> dict[str, Any]:
        """Write one row (same arguments as ``Trajectory.append``) and flush."""
        if vesicle is not None:
            v, f = np.asarray(vesicle.vertices), np.asarray(vesicle.faces)
        else:
            if vertices is None or "shapes/faces" not in self.h:
                raise ValueError("append needs a vesicle, or vertices with faces given to the writer")
            v, f = np.asarray(vertices), self.h["shapes/faces"][:]
        if "shapes/faces" not in self.h:
            self.h["shapes"].create_dataset("faces", data=f.astype(np.int64))
        row = _row(t, v, f, np.zeros((3, 3)) if S is None else S, Ca_x, step_change)
        self._append_row(row)
        return row

    def _append_row(self, row: dict[str, Any]) -> None:
        self.table.append(row)

    def add_shape(self, t: float, vertices: np.ndarray, faces: np.ndarray | None = None) -> None:
        """Append a shape snapshot and flush: shapes/t and shapes/vertices, or, when the mesh
        changes, the group shapes/<k:05d> with vertices, faces and the attribute t."""
        with uninterrupted():
            g = self.h["shapes"]
            v = np.asarray(vertices, dtype=float)
            if self.variable_mesh:
                k = int(g.attrs.get("n_shapes", 0))
                s = g.create_group(f"{k:05d}")
                s.attrs["t"] = float(t)
                s.create_dataset("vertices", data=v)
                mesh = faces if faces is not None else g["faces"][:]
                s.create_dataset("faces", data=np.asarray(mesh, dtype=np.int64))
                g.attrs["n_shapes"] = k + 1
                self.h.flush()
                return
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

    def write_final(self, vertices: np.ndarray, faces: np.ndarray | None = None) -> None:
        """Store the last shape (final/vertices, and final/faces if the mesh changed)."""
        g = self.h.require_group("final")
        for k in ("vertices", "faces"):
            if k in g:
                del g[k]
        g.create_dataset("vertices", data=np.asarray(vertices, dtype=float))
        if faces is not None:
            g.create_dataset("faces", data=np.asarray(faces, dtype=np.int64))
        self.h.flush()

    def add_remesh(self, event: dict[str, Any]) -> None:
        """Append a remesh event to remesh/ (one dataset per field of REMESH_FIELDS) and flush."""
        with uninterrupted():
            g = self.h.require_group("remesh")
            m = int(g.attrs.get("n_events", 0))
            for k in REMESH_FIELDS:
                if k not in g:
                    g.create_dataset(k, shape=(0,), maxshape=(None,), dtype="i8" if k in REMESH_INT_FIELDS else "f8")
                g[k].resize((m + 1,))
                g[k][m] = event[k]
            g.attrs["n_events"] = m + 1
            self.h.flush()

    def write_checkpoint(self, t: float, vertices: np.ndarray, **state: Any) -> None:
        """Replace ``checkpoint/``: time, vertices and any arrays or numbers needed to resume."""
        with uninterrupted():
            if "checkpoint" in self.h:
                del self.h["checkpoint"]
            g = self.h.create_group("checkpoint")
            g.attrs["t"] = float(t)
            g.attrs["n_rows"] = self.n
            g.attrs["n_shapes"] = int(self.h["shapes"].attrs.get("n_shapes", 0))
            g.attrs["n_remesh"] = int(self.h["remesh"].attrs.get("n_events", 0)) if "remesh" in self.h else 0
            g.create_dataset("vertices", data=np.asarray(vertices, dtype=float))
            for k, v in state.items():
                if np.ndim(v) == 0:
                    g.attrs[k] = v
                else:
                    g.create_dataset(k, data=np.asarray(v))
            self.h.flush()

    def truncate(self, n_rows: int, n_shapes: int | None = None, n_remesh: int | None = None) -> None:
        """Drop rows, snapshots and remesh events after the counts given (e.g. those written
        after the last checkpoint)."""
        with uninterrupted():
            self.table.truncate(n_rows)
            g = self.h["shapes"]
            if n_shapes is not None and self.variable_mesh:
                for name in [k for k in g if k.isdigit() and int(k) >= n_shapes]:
                    del g[name]
                g.attrs["n_shapes"] = n_shapes
            elif n_shapes is not None and "vertices" in g:
                g["t"].resize((n_shapes,))
                g["vertices"].resize((n_shapes,) + g["vertices"].shape[1:])
                g.attrs["n_shapes"] = n_shapes
            if n_remesh is not None and "remesh" in self.h:
                r = self.h["remesh"]
                for k in r:
                    r[k].resize((n_remesh,))
                r.attrs["n_events"] = n_remesh
            self.h.flush()

    def close(self) -> None:
        self.table.close()

    def __enter__(self) -> "TrajectoryWriter":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def read_shapes(h: Any) -> tuple[list[float], list[np.ndarray], list[np.ndarray | None]]:
    """(times, vertices, faces) of the snapshots of an open run file, in either layout of
    shapes/ (``snapshots.iter_snapshots``); faces None where the mesh is the run's one mesh."""
    from .snapshots import iter_snapshots
    snaps = list(iter_snapshots(h))
    variable = "shapes" in h and h["shapes"].attrs.get("layout", "") == "groups"
    return [x.t for x in snaps], [x.vertices for x in snaps], [x.faces if variable else None for x in snaps]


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
