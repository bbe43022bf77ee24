"""``stokestrap detect field.tif [--pixel-size UM] --out table.csv|table.h5 [--overlay o.png]``:
every vesicle of a field (and of every frame of a field stack): centre, radius, D, nu, a, flags.

Outputs follow README "Files and exit codes" as ``analyze``'s do: checked before any work, never
the input, an existing file only with --overwrite, locked, written to a temporary file and renamed.
"""
from __future__ import annotations

import argparse
import math
import warnings
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from .analyze import TABLES, write_table
from .stack_options import (add_output_arguments, api_error, check_outputs, check_stack_input, need_roifile,
                            written)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("stack", help="TIFF / ImageJ / OME-TIFF field, one frame or a stack (.nd2, .czi, .lif with stokestrap[formats])")
    p.add_argument("--pixel-size", type=float, default=None, metavar="UM",
                   help="object-space pixel size in um (default: from the file's metadata)")
    p.add_argument("--channel", type=int, default=None, help="channel of a multi-channel file (default 0)")
    p.add_argument("--min-radius", type=float, default=1.5, metavar="UM", help="smallest vesicle radius (um)")
    p.add_argument("--max-radius", type=float, default=30.0, metavar="UM", help="largest vesicle radius (um)")
    p.add_argument("--search-range", type=float, default=None, metavar="UM",
                   help="a stack: the farthest a vesicle moves between frames, um (default: half the median radius)")
    p.add_argument("--memory", type=int, default=3, metavar="N",
                   help="a stack: frames a vesicle may be missed and keep its particle number")
    p.add_argument("--no-link", action="store_true",
                   help="a stack: do not link the frames into tracks (no particle column; linking needs trackpy)")
    add_output_arguments(p, "the first (and last) frame with every contour found", "every contour")


def interrupted(args: argparse.Namespace) -> str:
    return (f"nothing was written ({args.out} is written only when every frame is searched, and an older "
            f"{Path(args.out).name} is left as it was); run the same command again")


def _outputs(args: argparse.Namespace) -> list[tuple[str, Path, tuple[str, ...]]]:
    outs = [("--out", Path(args.out), TABLES)]
    if args.overlay:
        outs.append(("--overlay", Path(args.overlay), (".png",)))
    if args.rois:
        outs.append(("--rois", Path(args.rois), (".zip",)))
    return outs


def check(args: argparse.Namespace, outs: list[tuple[str, Path, tuple[str, ...]]]) -> list[Path]:
    """Every check that needs no frame searched; the output paths to write."""
    src = check_stack_input(args)
    for option in ("min_radius", "max_radius"):
        v = getattr(args, option, None)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise ValueError(f"--{option.replace('_', '-')}: must be a number > 0 (um), got {v}")
    if getattr(args, "min_radius", None) is not None and not args.min_radius < args.max_radius:
        raise ValueError(f"--min-radius: must be below --max-radius ({args.max_radius}), got {args.min_radius}")
    if getattr(args, "search_range", None) is not None and not (math.isfinite(args.search_range) and args.search_range > 0):
        raise ValueError(f"--search-range: must be a number > 0 (um), got {args.search_range}")
    if getattr(args, "memory", 0) is not None and not 0 <= getattr(args, "memory", 0) <= 1000:
        raise ValueError(f"--memory: must be an integer in [0, 1000] (frames), got {args.memory}")
    return check_outputs(src, outs, args.overwrite)


def _write_overlay(found, path: Path) -> None:
    """The first and last frames side by side, every ring drawn (field_overlay's colours)."""
    from bisolver import files

    from stokestrap.imaging.overlay import field_overlay, save_png
    panels = [field_overlay(found.images[f], found.frames[f]) for f in sorted(found.frames)]
    with files.atomic_write(path) as tmp:
        save_png(tmp, np.hstack(panels))


def save_rois(path: Path, contours, names, table, meta) -> None:
    """Contours as ImageJ ROIs on their frames (stokestrap.imaging.rois), written atomically."""
    from bisolver import files

    from stokestrap.imaging.rois import contour_rois, write_rois
    rois = contour_rois(contours, names, frames=table["frame"].to_numpy(), n_frames=table.attrs["n_frames"],
                        channel=None if meta is None else meta.channel)
    with written("--rois", path), files.atomic_write(path) as tmp:
        write_rois(tmp, rois)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from bisolver import files

    from stokestrap.imaging.fields import detect_fields

    outputs = check(args, _outputs(args))
    if args.rois:
        need_roifile()
    out = outputs[0]

    def bar(it):
        return tqdm(it, desc="detect", unit="frame", disable=args.no_progress, leave=False)

    with ExitStack() as held:
        for path in outputs:   # one writer per output, from before the work to the rename
            held.enter_context(files.WriteLock(path))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)     # printed below from the table
                found = detect_fields(args.stack, args.pixel_size, channel=args.channel,
                                      min_radius_um=args.min_radius, max_radius_um=args.max_radius, progress=bar,
                                      link=False if args.no_link else None, search_range_um=args.search_range,
                                      memory=args.memory)
        except ValueError as exc:
            raise api_error(exc) from None
        except OSError as exc:
            raise ValueError(f"stack: cannot read {args.stack} ({exc})") from None
        table = found.table
        with written("--out", out):
            write_table(table, out)
        if args.overlay:
            with written("--overlay", args.overlay):
                _write_overlay(found, Path(args.overlay))
        if args.rois:
            if "particle" in table:
                names = [f"p{p:04d}-f{f:04d}" for p, f in zip(table["particle"], table["frame"])]
            else:
                names = [f"f{f:04d}-v{v:03d}" for f, v in zip(table["frame"], table["vesicle"])]
            save_rois(Path(args.rois), found.contours_px, names, table, found.meta)
    for w in table.attrs.get("warnings", []):
        print(f"warning: {w}")
    n_frames = table.attrs["n_frames"]
    n_aggr = sum(len(r.aggregates) for r in found.frames.values())
    linked = ""
    if "particle" in table:
        per = table.groupby("particle")["frame"].nunique()
        linked = (f"; linked into {len(per)} tracks ({int((per == n_frames).sum())} in every frame, search range "
                  f"{table.attrs['search_range_um']:.3g} um)")
    print(f"detect: {len(table)} vesicles in {n_frames} frame{'s' if n_frames != 1 else ''} of {args.stack} "
          f"({int(table['in_focus'].sum())} in focus, {int(table['touching'].sum())} touching, "
          f"{int(table['ok'].sum())} ok; {n_aggr} aggregates in the first{' and last' if n_frames > 1 else ''} "
          f"frame){linked}; pixel {table.attrs['pixel_size_um']:.4g} um; wrote {out}")
    return 0
