"""Shape snapshots of a run file, read through one function, and written as an XDMF time series
that ParaView plays as an animation.

``read_snapshots`` knows both layouts of ``shapes/`` (CONTRACT.md): today's fixed mesh
(``shapes/t`` (k,), ``shapes/vertices`` (k, N, 3), ``shapes/faces`` (M, 3), attribute
``n_shapes``) and the remeshing one, one group per snapshot (``shapes/00000/vertices``,
``shapes/00000/faces``, attribute ``t``), where N and M may change from one snapshot to the next.

``write_xdmf`` writes an XDMF 3 temporal collection, one uniform grid per snapshot with its
own geometry (and its own topology when the mesh changed), the arrays in an HDF5 file beside
it (``<name>.xdmf.h5``). meshio's TimeSeriesWriter is not used: it keeps one geometry for
every step (the shape would not move) and writes its HDF5 file into the working directory
under the XDMF's stem, so ``run.xdmf`` would overwrite the run file ``run.h5`` next to it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator
from xml.sax.saxutils import escape, quoteattr

import numpy as np


@dataclass(frozen=True)
class Snapshot:
    """One stored shape: time (solver units), vertices (N, 3), faces (M, 3)."""

    t: float
    vertices: np.ndarray
    faces: np.ndarray


def _is_snapshot_group(obj: Any) -> bool:
    return hasattr(obj, "keys") and "vertices" in obj and "faces" in obj


def iter_snapshots(h: Any) -> Iterator[Snapshot]:
    """The snapshots of an open run file (h5py.File or group holding ``shapes/``), in time order."""
    if "shapes" not in h:
        return
    g = h["shapes"]
    groups = sorted(k for k in g.keys() if _is_snapshot_group(g[k]))
    if groups:   # remeshing layout: shapes/00000/{vertices, faces}, attribute t
        for k in groups:
            s = g[k]
            yield Snapshot(float(s.attrs["t"]), s["vertices"][()], s["faces"][()])
        return
    if "vertices" not in g or "t" not in g:
        return
    n = int(g.attrs.get("n_shapes", len(g["t"])))
    faces = g["faces"][()]
    for i in range(n):
        yield Snapshot(float(g["t"][i]), g["vertices"][i], faces)


def read_snapshots(path: str | Path) -> list[Snapshot]:
    """Every shape snapshot of the run file at ``path`` (either layout of ``shapes/``)."""
    import h5py
    with h5py.File(path, "r") as h:
        return list(iter_snapshots(h))


def count_snapshots(path: str | Path) -> int:
    """How many snapshots the run file holds (without reading them)."""
    import h5py
    with h5py.File(path, "r") as h:
        if "shapes" not in h:
            return 0
        g = h["shapes"]
        groups = [k for k in g.keys() if _is_snapshot_group(g[k])]
        if groups:
            return len(groups)
        if "vertices" not in g or "t" not in g:
            return 0
        return int(g.attrs.get("n_shapes", len(g["t"])))


def _data_item(heavy: str, path: str, a: np.ndarray) -> str:
    kind, precision = ("Int", 8) if np.issubdtype(a.dtype, np.integer) else ("Float", 8)
    dims = " ".join(str(d) for d in a.shape)
    return (f'<DataItem Dimensions="{dims}" NumberType="{kind}" Precision="{precision}" Format="HDF">'
            f"{escape(heavy)}:{path}</DataItem>")


def write_xdmf(snapshots: list[Snapshot], out: str | Path, attrs: dict[str, Any] | None = None,
               progress: Any = None) -> tuple[Path, Path]:
    """Write ``snapshots`` as an XDMF temporal collection ``out`` (.xdmf) with its arrays in
    ``<out>.h5``; returns (xdmf path, HDF5 path). Each step has point data ``displacement``
    (from the first shape) while the mesh keeps its vertices. ``attrs`` (e.g. the run's nu, Ca,
    De) are kept as attributes of the HDF5 file; ``progress`` wraps the snapshot loop (tqdm)."""
    import h5py

    from ..files import atomic_write
    if not snapshots:
        raise ValueError("no shape snapshots to write")
    out = Path(out)
    heavy = out.with_name(out.name + ".h5")
    grids = []
    first = snapshots[0]
    faces_path = None
    last_faces = None
    loop = progress(list(enumerate(snapshots))) if progress is not None else enumerate(snapshots)
    with atomic_write(heavy) as tmp_heavy, atomic_write(out) as tmp_out, h5py.File(tmp_heavy, "w") as f:
        for key, value in (attrs or {}).items():
            if isinstance(value, (int, float, str, np.integer, np.floating)):
                f.attrs[key] = value
        f.attrs["t"] = np.array([s.t for s in snapshots], dtype=float)
        for i, s in loop:
            v = np.asarray(s.vertices, dtype=np.float64)
            faces = np.asarray(s.faces, dtype=np.int64)
            name = f"{i:05d}"
            f.create_dataset(f"vertices/{name}", data=v)
            if last_faces is None or faces.shape != last_faces.shape or not np.array_equal(faces, last_faces):
                faces_path = f"/faces/{name}"
                f.create_dataset(faces_path, data=faces)
                last_faces = faces
            items = [f'<Time Value="{s.t!r}"/>',
                     f'<Topology TopologyType="Triangle" NumberOfElements="{len(faces)}" NodesPerElement="3">'
                     + _data_item(heavy.name, faces_path, faces) + "</Topology>",
                     '<Geometry GeometryType="XYZ">' + _data_item(heavy.name, f"/vertices/{name}", v) + "</Geometry>"]
            if v.shape == np.shape(first.vertices):
                d = v - np.asarray(first.vertices, dtype=np.float64)
                f.create_dataset(f"displacement/{name}", data=d)
                items.append('<Attribute Name="displacement" AttributeType="Vector" Center="Node">'
                             + _data_item(heavy.name, f"/displacement/{name}", d) + "</Attribute>")
            grids.append(f'<Grid Name={quoteattr("shape " + name)} GridType="Uniform">'
                         + "".join(items) + "</Grid>")
        f.close()
        xml = ('<?xml version="1.0"?>\n<Xdmf Version="3.0">\n<Domain>\n'
               '<Grid Name="shape history" GridType="Collection" CollectionType="Temporal">\n'
               + "\n".join(grids) + "\n</Grid>\n</Domain>\n</Xdmf>\n")
        tmp_out.write_text(xml)
    return out, heavy
