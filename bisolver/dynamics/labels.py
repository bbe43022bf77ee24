"""Names, units and dimensions of a trajectory's series, for labelled files and tables.

One place for what the arrays of a ``Trajectory`` mean: the HDF5 writer attaches them to the
file (dimension scales and ``units``/``long_name`` attributes, netCDF-4 style, so that
``xarray.open_dataset(run.h5, engine="h5netcdf")`` names the dimensions ``t``, ``i``, ``j``
and ``xarray.open_dataset(run.h5, engine="h5netcdf", group="shapes")`` gives ``t``,
``vertex``, ``xyz``, ``face``, ``corner``), and ``to_xarray``/``to_dataframe`` build the same
labels in memory. Units are the solver's: lengths in a = sqrt(A / 4 pi), time in
mu_out a^3 / kappa; "1" is dimensionless (CF convention).
"""
from __future__ import annotations

from typing import Any

import numpy as np

TIME_UNIT = "mu_out a^3 / kappa"
AXES = ("x", "y", "z")

SERIES_ATTRS: dict[str, dict[str, str]] = {
    "t": {"units": TIME_UNIT, "long_name": "time"},
    "D": {"units": "1", "long_name": "deformation (lx - ly) / (lx + ly)"},
    "lx": {"units": "a", "long_name": "extent along x"},
    "ly": {"units": "a", "long_name": "extent along y"},
    "lz": {"units": "a", "long_name": "extent along z"},
    "area": {"units": "a^2", "long_name": "surface area"},
    "volume": {"units": "a^3", "long_name": "enclosed volume"},
    "Ca_x": {"units": "1", "long_name": "instantaneous strain rate along x, -Ca sin(2 pi De t)"},
    "N1": {"units": "1", "long_name": "first normal stress difference S_xx - S_yy"},
    "N2": {"units": "1", "long_name": "second normal stress difference S_yy - S_zz"},
    "S": {"units": "1", "long_name": "stresslet coefficient S_ij = S~_ij / (Ca V)"},
    "asymmetry": {"units": "1", "long_name": "end-bulb asymmetry (V+ - V-) / (V+ + V-) along the long axis"},
    "step_area_change": {"units": "1", "long_name": "relative area change of the step before the projection"},
    "step_volume_change": {"units": "1", "long_name": "relative volume change of the step before the projection"},
    "min_angle_deg": {"units": "degree", "long_name": "smallest triangle angle of the mesh"},
}
SERIES_DIMS: dict[str, tuple[str, ...]] = {"S": ("i", "j")}
SCALAR_SERIES = ("D", "lx", "ly", "lz", "area", "volume", "Ca_x", "N1", "N2", "asymmetry", "step_area_change",
                 "step_volume_change", "min_angle_deg")   # the (t,) series of to_xarray/to_dataframe
COORDS: dict[str, Any] = {"i": list(AXES), "j": list(AXES), "xyz": list(AXES)}

SHAPES_ATTRS: dict[str, dict[str, str]] = {
    "t": {"units": TIME_UNIT, "long_name": "time of the snapshot"},
    "vertices": {"units": "a", "long_name": "vertex positions"},
    "faces": {"units": "1", "long_name": "vertex indices of each triangle, outward orientation"},
}


def label_shapes(group: Any) -> None:
    """Dimension scales and units of a ``shapes/`` group in today's layout (t, vertices, faces);
    what is not there yet is left for a later call."""
    from ..files import dimension_scale, label_axes
    if "t" in group:
        dimension_scale(group, "t")
        label_axes(group, "t", ("t",), attrs=SHAPES_ATTRS["t"])
    if "vertices" in group and "t" in group:
        label_axes(group, "vertices", ("t", "vertex", "xyz"), COORDS, SHAPES_ATTRS["vertices"])
    if "faces" in group and group["faces"].ndim == 2:
        label_axes(group, "faces", ("face", "corner"), None, SHAPES_ATTRS["faces"])


def trajectory_dataset(traj: Any) -> Any:
    """The trajectory as an ``xarray.Dataset``: the series on dimension ``t``, S on (t, i, j),
    the snapshots (when there are any, on their own time ``t_shape``) as ``shape_vertices``
    (t_shape, vertex, xyz), with units and long names; the run's attributes as ``attrs``."""
    import xarray as xr
    t = traj.t
    data = {name: ("t", getattr(traj, name), dict(SERIES_ATTRS[name])) for name in
            SCALAR_SERIES}
    data["S"] = (("t", "i", "j"), traj.S, dict(SERIES_ATTRS["S"]))
    coords: dict[str, Any] = {"t": ("t", t, dict(SERIES_ATTRS["t"])), "i": list(AXES), "j": list(AXES)}
    if traj.shape_t and len({np.shape(v) for v in traj.shape_vertices}) == 1:
        coords["t_shape"] = ("t_shape", np.asarray(traj.shape_t, dtype=float), dict(SHAPES_ATTRS["t"]))
        coords["xyz"] = list(AXES)
        data["shape_vertices"] = (("t_shape", "vertex", "xyz"), np.asarray(traj.shape_vertices, dtype=float),
                                  dict(SHAPES_ATTRS["vertices"]))
    attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in traj.attrs.items()}
    return xr.Dataset(data, coords=coords, attrs=attrs)


def trajectory_dataframe(traj: Any) -> Any:
    """The series as a ``pandas.DataFrame`` indexed by t: D, lx, ly, lz, area, volume, Ca_x,
    N1, N2 and the nine S_xx ... S_zz; ``df.attrs`` holds the run's attributes and the units."""
    import pandas as pd
    cols: dict[str, Any] = {name: getattr(traj, name) for name in
                            SCALAR_SERIES}
    S = traj.S
    for a, p in enumerate(AXES):
        for b, q in enumerate(AXES):
            cols[f"S_{p}{q}"] = S[:, a, b]
    df = pd.DataFrame(cols, index=pd.Index(traj.t, name="t"))
    units = {name: SERIES_ATTRS[name]["units"] for name in SERIES_ATTRS if name in df.columns or name == "t"}
    units.update({c: "1" for c in df.columns if c.startswith("S_")})
    df.attrs = {**{k: (v.item() if hasattr(v, "item") else v) for k, v in traj.attrs.items()}, "units": units}
    return df
