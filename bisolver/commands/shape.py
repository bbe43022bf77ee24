"""``bisolver shape``: build, relax and describe an equilibrium vesicle; write its mesh."""
from __future__ import annotations

import argparse
import time

import numpy as np

from ..ranges import LEVEL_RANGE, NU_RANGE, check_level, check_nu


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--nu", type=float, required=True,
                   help=f"reduced volume, {NU_RANGE[0]:g} <= nu <= {NU_RANGE[1]:g}")
    p.add_argument("--level", type=int, default=3,
                   help=f"icosphere subdivision level {LEVEL_RANGE[0]}..{LEVEL_RANGE[1]} (default 3: 642 vertices)")
    p.add_argument("--shape", default="prolate",
                   help="prolate (long axis x) | oblate (axis z) | sphere (nu = 1) (default prolate)")
    p.add_argument("--no-relax", action="store_true", help="keep the spheroid, do not relax")
    p.add_argument("--tol", type=float, default=1e-4, help="relaxation tolerance (relative predicted energy decrease)")
    p.add_argument("--max-iter", type=int, default=2000, help="maximum relaxation iterations")
    p.add_argument("--out", default=None, help="mesh file to write: .vtk, .vtu, .ply or .obj (default: none, describe only)")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--no-progress", dest="no_progress", action="store_true", help="no progress bar")
    p.add_argument("--quiet", dest="no_progress", action="store_true", help=argparse.SUPPRESS)   # the old spelling


def run(args: argparse.Namespace) -> int:
    from ..surface.equilibrium import relax
    from ..surface.export import FORMATS, write_mesh
    from ..surface.construction import spheroid_vesicle

    from ..files import check_output_path
    if args.out is not None:
        check_output_path(args.out, "--out", overwrite=args.overwrite, suffixes=tuple(sorted(FORMATS)))
    check_nu(args.nu, "--nu")
    check_level(args.level, "--level")
    if not (np.isfinite(args.tol) and args.tol > 0):
        raise ValueError(f"--tol must be > 0, got {args.tol}")
    if args.max_iter < 1:
        raise ValueError(f"--max-iter must be >= 1, got {args.max_iter}")
    t0 = time.perf_counter()
    try:
        ves = spheroid_vesicle(args.nu, args.level, args.shape)
    except ValueError as exc:      # "nu must be ..." -> "--nu must be ..." (the option, as every command names it)
        msg = str(exc)
        raise ValueError(f"--{msg}" if msg.split(" ", 1)[0] in ("nu", "level", "shape") else msg) from None
    rep = None
    if not args.no_relax and args.shape != "sphere":
        ves, rep = relax(ves, tol=args.tol, max_iter=args.max_iter, progress=not args.no_progress, return_report=True)
    lx, ly, lz = ves.lengths()
    W = ves.bending_energy()
    rows = [
        ("shape", args.shape), ("level", f"{args.level} ({len(ves.vertices)} vertices, {len(ves.faces)} triangles)"),
        ("area", f"{ves.area:.10f}  (4 pi = {4 * np.pi:.10f})"), ("volume", f"{ves.volume:.10f}"),
        ("nu", f"{ves.reduced_volume:.10f}"), ("lx, ly, lz", f"{lx:.5f}, {ly:.5f}, {lz:.5f}"),
        ("D", f"{ves.deformation():+.5f}"), ("W/8pi", f"{W / (8 * np.pi):.6f}"),
        ("min angle", f"{ves.min_angle_deg():.2f} deg"),
    ]
    if rep is not None:
        rows.append(("relaxation", f"{rep.iterations} iterations, {rep.seconds:.2f} s, "
                                   f"{'converged' if rep.converged else 'NOT converged'}"))
    for k, val in rows:
        print(f"{k:>11}: {val}")
    if args.out is not None:
        from ..surface.curvature import mean_curvature

        write_mesh(ves, args.out, point_data={"H": mean_curvature(ves.vertices, ves.faces)})
    dt = time.perf_counter() - t0
    where = f" -> {args.out}" if args.out else ""
    print(f"shape: {args.shape} nu={ves.reduced_volume:.4f} level {args.level}: W/8pi={W / (8 * np.pi):.5f}, "
          f"D={ves.deformation():+.4f}, {dt:.1f} s{where}")
    return 0
