"""``bisolver run``: simulate one vesicle in LAOE (or steady planar extension) and write HDF5.

Example: bisolver run --nu 0.85 --ca 28.8 --de 6.4 --lam 1 --cycles 10 --level 3 --out run.h5
Exit codes: 0 done, 2 bad parameters, 3 the run could not continue (``SimulationError``; the
file keeps the run up to its last checkpoint), 130/143 interrupted (likewise; continue it with
the same command and ``--resume``). An existing --out is refused unless --overwrite or --resume.
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path
from typing import TYPE_CHECKING

from ..ranges import LEVEL_RANGE, NU_RANGE, check_level, check_nu

if TYPE_CHECKING:   # (the CLI imports the solver only when it runs)
    from ..dynamics.settings import SolverSettings

SNAPSHOTS_PER_CYCLE = 16
"""Default shape snapshots per flow period T (LAOE) or per run (planar), each taken at the
first step on or after its time (so a little fewer with coarse steps): enough for ``bisolver
plot --snapshots`` (8 over the last cycle) and for a smooth animation of ``bisolver export``."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--nu", type=float, default=0.85,
                   help=f"reduced volume, {NU_RANGE[0]:g} <= nu <= {NU_RANGE[1]:g} (default 0.85)")
    p.add_argument("--ca", type=float, default=10.0, help="capillary number Ca > 0 (default 10)")
    p.add_argument("--de", type=float, default=1.0, help="Deborah number De > 0 (LAOE; default 1)")
    p.add_argument("--lam", type=float, default=1.0, help="viscosity ratio mu_in/mu_out >= 0 (default 1)")
    p.add_argument("--cycles", type=float, default=1.0, help="number of flow cycles > 0 (default 1)")
    p.add_argument("--level", type=int, default=3,
                   help=f"icosphere level {LEVEL_RANGE[0]}..{LEVEL_RANGE[1]} (default 3: 642 vertices)")
    p.add_argument("--flow", choices=("laoe", "planar"), default="laoe",
                   help="laoe (default) or planar (steady extension; runs cycles/De time units)")
    p.add_argument("--shape", choices=("prolate", "oblate"), default="prolate", help="initial shape family (default prolate)")
    p.add_argument("--out", type=Path, required=True, help="output HDF5 file")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--resume", action="store_true",
                   help="continue a killed run from its last checkpoint (the same command line plus --resume)")
    g.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    p.add_argument("--dt", type=float, default=None,
                   help="fixed time step (turns adaptivity off unless --tol; default: none, adaptive steps)")
    p.add_argument("--tol", type=float, default=None, help="local error tolerance per step (default 2e-4)")
    p.add_argument("--scheme", choices=("sbdf2", "semi-implicit", "explicit"), default="sbdf2",
                   help="sbdf2 (second order, default), semi-implicit (Euler) or explicit (reference)")
    p.add_argument("--fit-ridge", type=float, default=0.0,
                   help="ridge 0..1 on the curvature fits (default 0; 1e-3 with --scheme semi-implicit gets "
                        "level-4 vesicles through LAOE flow reversals, docs/solver.md)")
    p.add_argument("--conservation-tol", type=float, default=None,
                   help="retry an adaptive step shorter when it changes area or volume by more than this before "
                        "the projection (default: no bound; 1e-4 holds remeshed runs to it, docs/solver.md)")
    p.add_argument("--step-ceiling", type=float, default=None,
                   help="hold adaptive steps below this fraction (0, 1] of the last step the error estimate "
                        "rejected, a bound that rises 1 %% per step (default: none; 0.9 stops the rejection "
                        "cycles at a stability limit, docs/solver.md)")
    p.add_argument("--order-drop-after", type=int, default=None,
                   help="retry an sbdf2 step as semi-implicit Euler after this many error rejections "
                        "(default: never; 2 carries lambda 10 through compression, docs/solver.md)")
    p.add_argument("--snapshot-every", type=float, default=None,
                   help=f"time between shape snapshots (default: T/{SNAPSHOTS_PER_CYCLE} = 1/({SNAPSHOTS_PER_CYCLE} De) "
                        f"for LAOE, the run's duration/{SNAPSHOTS_PER_CYCLE} for planar)")
    p.add_argument("--remesh", action="store_true",
                   help="the mesh follows the shape: split, collapse, flip, smooth when quality or resolution "
                        "asks (docs/solver.md, 'Remeshing'); the start is the next level's equilibrium sampled on "
                        "this level's mesh; default: the starting connectivity throughout")
    p.add_argument("--resolution-every", type=int, default=None,
                   help="with --remesh: steps between the checks of the edges against the size field (default: "
                        "10; 1 with --conservation-tol 1e-4 carries the Ca 300-1000 flips, docs/solver.md)")
    p.add_argument("--angle-guard", type=float, default=None,
                   help="with --remesh: retry a step shorter when it takes the smallest triangle angle below this "
                        "many degrees (default: off; 15 holds the Ca 300 flips to it, docs/solver.md)")
    p.add_argument("--min-edge", type=float, default=None,
                   help="with --remesh: the remesher's smallest target edge, in units of a (default 0.02; 0.04 "
                        "with --strong-flow)")
    p.add_argument("--max-vertices", type=int, default=None,
                   help="with --remesh: the remesher stops refining at this many vertices (default 8000; 1500 "
                        "with --strong-flow)")
    p.add_argument("--strong-flow", action="store_true",
                   help="the strong-flow recipe: --remesh, --tol 1e-3, --conservation-tol 1e-4, --step-ceiling 0.9, "
                        "--order-drop-after 2, --resolution-every 1, --angle-guard 15, --min-edge 0.04, "
                        "--max-vertices 1500 (each flag given replaces its part); measured at Ca 300-1000, lambda "
                        "0.1-10 (docs/solver.md, 'Strong-flow recipe')")
    p.add_argument("--ade-alpha", type=float, default=None,
                   help="area-difference elasticity alpha_bar >= 0 beside Helfrich bending (docs/ade.md; default: none)")
    p.add_argument("--ade-delta-a0", type=float, default=None,
                   help="ADE's relaxed reduced area difference (1 for a sphere; needs --ade-alpha; default: the "
                        "starting equilibrium's own, so that it stays at rest without flow)")
    p.add_argument("--droplet", action="store_true",
                   help="a clean drop instead of a vesicle (drop units: --ca is mu eps0 a / gamma, --de is "
                        "mu a / (gamma T); --nu, --shape, --scheme and --fit-ridge do not apply; no --resume; "
                        "the file is written when the run ends; docs/droplets.md)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def snapshot_every(args: argparse.Namespace) -> float:
    """--snapshot-every, or its default: 16 snapshots per LAOE period (per run for planar flow)."""
    if args.snapshot_every is not None:
        return args.snapshot_every
    span = 1.0 / args.de if args.flow == "laoe" else args.cycles / args.de
    return span / SNAPSHOTS_PER_CYCLE


def _check(args: argparse.Namespace) -> None:
    def bad(name: str, rng: str, val) -> None:
        raise ValueError(f"--{name} must be {rng}, got {val}")

    if args.strong_flow:
        if args.droplet:
            raise ValueError("--strong-flow: not available with --droplet (the recipe is the vesicle solver's)")
        args.remesh = True   # the recipe's remesher settings need the remesher
    check_nu(args.nu, "--nu")
    if not (math.isfinite(args.ca) and args.ca > 0):
        bad("ca", "> 0", args.ca)
    if not (math.isfinite(args.de) and args.de > 0):
        bad("de", "> 0", args.de)
    if not (math.isfinite(args.lam) and args.lam >= 0):
        bad("lam", ">= 0", args.lam)
    if not (math.isfinite(args.cycles) and args.cycles > 0):
        bad("cycles", "> 0", args.cycles)
    check_level(args.level, "--level")
    if args.dt is not None and not (math.isfinite(args.dt) and args.dt > 0):
        bad("dt", "> 0", args.dt)
    if args.tol is not None and not (math.isfinite(args.tol) and args.tol > 0):
        bad("tol", "> 0", args.tol)
    if not (math.isfinite(args.fit_ridge) and 0.0 <= args.fit_ridge <= 1.0):
        bad("fit-ridge", "in [0, 1]", args.fit_ridge)
    if args.conservation_tol is not None and not (math.isfinite(args.conservation_tol) and args.conservation_tol > 0):
        bad("conservation-tol", "> 0", args.conservation_tol)
    if args.step_ceiling is not None and not (math.isfinite(args.step_ceiling) and 0 < args.step_ceiling <= 1):
        bad("step-ceiling", "in (0, 1]", args.step_ceiling)
    if args.order_drop_after is not None and args.order_drop_after < 1:
        bad("order-drop-after", ">= 1", args.order_drop_after)
    if args.resolution_every is not None:
        if args.resolution_every < 1:
            bad("resolution-every", ">= 1", args.resolution_every)
        if not args.remesh:
            raise ValueError("--resolution-every needs --remesh or --strong-flow (it sets when the remesher checks "
                             "the mesh)")
    for name in ("min_edge", "max_vertices"):
        if getattr(args, name) is not None and not args.remesh:
            raise ValueError(f"--{name.replace('_', '-')} needs --remesh or --strong-flow (it sets the remesher's "
                             "size field)")
    if args.min_edge is not None and not (math.isfinite(args.min_edge) and 0 < args.min_edge <= 1):
        bad("min-edge", "in (0, 1] (units of a)", args.min_edge)
    if args.max_vertices is not None and args.max_vertices < 12:
        bad("max-vertices", ">= 12", args.max_vertices)
    if args.angle_guard is not None:
        if not (math.isfinite(args.angle_guard) and 0 <= args.angle_guard < 60):
            bad("angle-guard", "in [0, 60) degrees", args.angle_guard)
        if not args.remesh:
            raise ValueError("--angle-guard needs --remesh or --strong-flow (without it no remesh repairs the mesh "
                             "after a step)")
    if args.snapshot_every is not None and not (math.isfinite(args.snapshot_every) and args.snapshot_every > 0):
        bad("snapshot-every", "> 0", args.snapshot_every)
    if args.ade_alpha is not None and not (math.isfinite(args.ade_alpha) and 0 <= args.ade_alpha <= 1e6):
        bad("ade-alpha", "in [0, 1e6]", args.ade_alpha)
    if args.ade_delta_a0 is not None:
        if args.ade_alpha is None:
            raise ValueError("--ade-delta-a0 needs --ade-alpha (the strength of the area-difference elasticity)")
        if not (math.isfinite(args.ade_delta_a0) and 0 < args.ade_delta_a0 <= 10):
            bad("ade-delta-a0", "in (0, 10]", args.ade_delta_a0)
    if args.droplet and args.ade_alpha is not None:
        raise ValueError("--ade-alpha: not available with --droplet (a drop has no bilayer)")
    from ..files import check_output_path
    check_output_path(args.out, "--out", overwrite=args.overwrite, resume=args.resume, suffixes=(".h5", ".hdf5"))
    if args.dt is not None:
        from ..dynamics.settings import SolverSettings
        dt_min = SolverSettings().dt_min
        if args.dt < dt_min:
            bad("dt", f">= dt_min = {dt_min:g} (the smallest step the solver takes)", args.dt)


def interrupted(args: argparse.Namespace) -> str:
    return (f"{args.out} keeps the run up to its last checkpoint; continue it with the same command "
            f"and --resume")


def _resumed_vesicle(args: argparse.Namespace):
    """The vesicle the run in --out started from (its first snapshot, or its checkpoint at
    t = 0), after checking --nu and --level against the run's: simulate then continues from
    the file's checkpoint."""
    import h5py
    import numpy as np

    import bisolver
    from ..dynamics.trajectory import checkpoint_of, read_shapes
    with h5py.File(args.out, "r") as h:
        ck = checkpoint_of(h)
        if ck is None:
            raise ValueError(f"--resume: {args.out} has no checkpoint (not a run written by bisolver run); "
                             "refusing to overwrite it")
        nu_file = float(h.attrs.get("nu", float("nan")))
        level_file = int(h.attrs.get("level", -1))
        times, shapes, shape_faces = read_shapes(h)
        first_faces = h["shapes/faces"][:] if "shapes/faces" in h else None
    # the vesicle comes from the file, so these two would otherwise be ignored silently
    if not abs(nu_file - args.nu) <= 1e-6:
        raise ValueError(f"--nu {args.nu} differs from the run in {args.out} (nu = {nu_file:.6g}); "
                         f"resume with the run's own parameters")
    if level_file != args.level:
        raise ValueError(f"--level {args.level} differs from the run in {args.out} (level = {level_file}); "
                         f"resume with the run's own parameters")
    if times and times[0] == 0.0:
        faces = shape_faces[0] if shape_faces[0] is not None else first_faces
        return bisolver.Vesicle(vertices=np.asarray(shapes[0]), faces=faces)
    faces = ck["faces"] if "faces" in ck else first_faces   # killed before its first snapshot: still at t = 0
    return bisolver.Vesicle(vertices=np.asarray(ck["vertices"]), faces=faces)


def _run_droplet(args: argparse.Namespace, flow, t_end: float) -> int:
    """``bisolver run --droplet``: a clean drop (bisolver.make_droplet), written at the end."""
    import bisolver
    if args.resume:
        raise ValueError("--resume: not available with --droplet (a drop's run is written when it ends)")
    t0 = time.perf_counter()
    try:
        traj = bisolver.simulate(bisolver.make_droplet(args.level), flow, lam=args.lam, t_end=t_end, dt=args.dt,
                                 tol=args.tol, snapshot_every=snapshot_every(args), progress=not args.no_progress,
                                 remesh=args.remesh)
    except bisolver.SimulationError as exc:
        import sys
        print(f"bisolver run: {exc}; nothing was written (try a finer --level or a smaller --tol)", file=sys.stderr)
        return 3
    from ..files import atomic_write
    with atomic_write(args.out) as tmp:        # complete or absent, the checked --out (--overwrite) replaced
        traj.to_hdf5(tmp)
    D = traj.D
    print(f"bisolver run: droplet Ca={args.ca} De={args.de} lam={args.lam} level={args.level}: {len(D) - 1} steps "
          f"in {time.perf_counter() - t0:.1f} s to t={traj.t[-1]:.4g}; D in [{D.min():+.3f}, {D.max():+.3f}], "
          f"volume drift {traj.volume[-1] / traj.volume[0] - 1:.1e} -> {args.out}")
    return 0


UNFLAGGED_SETTINGS = ("single_layer_dtype", "double_layer_dtype", "gmres_rtol")   # a resumed run keeps the file's


def _settings(args: argparse.Namespace) -> SolverSettings:
    """The solver settings the command line sets (the rest at their defaults; resumed, the
    settings it has no flag for, UNFLAGGED_SETTINGS, as the run in --out had them)."""
    from ..dynamics.settings import STRONG_FLOW, STRONG_FLOW_REMESH, SolverSettings
    from ..surface.remesh import RemeshSettings
    def given(values: dict) -> dict:
        return {k: v for k, v in values.items() if v is not None}
    flagged = given({"conservation_tol": args.conservation_tol, "step_ceiling": args.step_ceiling,
                     "order_drop_after": args.order_drop_after})
    remesh_flagged = given({"resolution_every": args.resolution_every, "step_angle_guard_deg": args.angle_guard,
                            "min_edge": args.min_edge, "max_vertices": args.max_vertices})
    if args.strong_flow:   # the recipe, each flag given replacing its part (--tol and --remesh reach simulate)
        flagged, remesh_flagged = {**STRONG_FLOW, **flagged}, {**STRONG_FLOW_REMESH, **remesh_flagged}
    remesh = {"remesh_options": RemeshSettings(**remesh_flagged)} if remesh_flagged else {}
    unflagged = {}
    if args.resume:
        import h5py

        from ..dynamics.simulate import run_setting
        with h5py.File(args.out, "r") as h:
            unflagged = {name: run_setting(dict(h.attrs), name) for name in UNFLAGGED_SETTINGS}
    return SolverSettings(fit_ridge=args.fit_ridge, **flagged, **unflagged, **remesh)


def _rejected(attrs: dict) -> str:
    """'R rejected' and, when R > 0, its causes (``StepperView.rejected_by``)."""
    from ..dynamics.step_loop import REJECTION_CAUSES
    total = attrs.get("rejected_steps", 0)
    causes = [f"{attrs[f'rejected_{c}_steps']} {c}" for c in REJECTION_CAUSES
              if attrs.get(f"rejected_{c}_steps")]
    return f"{total} rejected" + (f": {', '.join(causes)}" if total and causes else "")


def run(args: argparse.Namespace) -> int:
    _check(args)
    import bisolver

    flow = bisolver.LAOE(Ca=args.ca, De=args.de) if args.flow == "laoe" else bisolver.PlanarExtension(Ca=args.ca)
    t_end = args.cycles / args.de
    if args.droplet:
        return _run_droplet(args, flow, t_end)
    if args.resume:
        v = _resumed_vesicle(args)
    else:
        nu = args.nu
        shape = "sphere" if nu == 1.0 else args.shape
        # remeshed runs start from the next level's equilibrium sampled on this level's mesh:
        # the coarse mesh's own can be far off (nu 0.64 at level 3: dimpled tips; make_vesicle)
        finer = args.level + 1 if args.remesh and args.level < 5 and nu < 1.0 else None
        ade = None if args.ade_alpha is None or args.ade_delta_a0 is None else bisolver.ADE(args.ade_alpha,
                                                                                           args.ade_delta_a0)
        v = bisolver.make_vesicle(nu=nu, level=args.level, shape=shape, relax=nu < 1.0, relax_level=finer, ade=ade)
    if args.ade_alpha is not None and v.ade is None:   # resumed, or ADE-neutral: the start's own Delta a
        da0 = v.area_difference() if args.ade_delta_a0 is None else args.ade_delta_a0
        v = bisolver.Vesicle(v.vertices, v.faces, bisolver.ADE(args.ade_alpha, da0))
    t0 = time.perf_counter()
    try:
        traj = bisolver.simulate(v, flow, lam=args.lam, t_end=t_end, dt=args.dt, scheme=args.scheme, tol=args.tol,
                                 output=args.out, snapshot_every=snapshot_every(args), progress=not args.no_progress,
                                 resume=args.resume, settings=_settings(args), remesh=args.remesh)
    except bisolver.SimulationError as exc:
        import sys
        print(f"bisolver run: {exc}; {args.out} keeps the run up to its last checkpoint "
              f"(try a finer --level or a smaller --tol)", file=sys.stderr)
        return 3
    wall = time.perf_counter() - t0
    dA, dV = traj.drift()
    D = traj.D
    print(f"bisolver run: nu={args.nu} Ca={args.ca} De={args.de} lam={args.lam} level={args.level} "
          f"{args.scheme}: {traj.attrs.get('steps', len(D))} steps ({_rejected(traj.attrs)}) "
          f"in {wall:.1f} s to t={traj.t[-1]:.4g}; D in [{D.min():+.3f}, {D.max():+.3f}], area drift {dA:.1e}, "
          f"volume drift {dV:.1e}, min angle {traj.attrs.get('min_angle_deg', float('nan')):.1f} deg"
          + (f", {len(traj.remesh)} remeshes ({traj.attrs.get('futile_remeshes', 0)} more dropped as futile, "
             f"{int(traj.remesh['capped'].sum())} held short of the size field by --max-vertices; "
             f"{len(traj.final.vertices)} vertices at the end)" if args.remesh else "")
          + (f", ADE alpha {v.ade.alpha:g} delta_a0 {v.ade.delta_a0:.4f}" if v.ade is not None else "")
          + f" -> {args.out}")
    return 0
