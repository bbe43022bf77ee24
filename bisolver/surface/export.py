"""Write a vesicle mesh for ParaView & co. with meshio; the format follows the file suffix."""
from __future__ import annotations

from pathlib import Path

import numpy as np

FORMATS = {".vtk": "vtk", ".vtu": "vtu", ".ply": "ply", ".obj": "obj"}


def write_mesh(vesicle, path: str | Path, point_data: dict[str, np.ndarray] | None = None) -> Path:
    """Write ``vesicle`` (anything with .vertices (N,3) and .faces (M,3)) to ``path``.

    Suffix .vtk, .vtu, .ply or .obj selects the format. ``point_data``: optional per-vertex
    arrays (e.g. {"H": H}); VTK/VTU keep them. Returns the path.
    """
    import meshio

    p = Path(path)
    fmt = FORMATS.get(p.suffix.lower())
    if fmt is None:
        raise ValueError(f"out: unsupported mesh format {p.suffix!r}; use one of {sorted(FORMATS)}")
    pd = {}
    if point_data and fmt in ("vtk", "vtu"):
        pd = {k: np.asarray(val, dtype=float) for k, val in point_data.items()}
    mesh = meshio.Mesh(np.asarray(vesicle.vertices, dtype=float), [("triangle", np.asarray(vesicle.faces, dtype=np.int64))],
                       point_data=pd)
    if not p.parent.exists():
        raise FileNotFoundError(f"folder {p.parent} does not exist (create it first)")
    meshio.write(p, mesh, file_format=fmt)
    return p
