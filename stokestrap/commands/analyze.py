"""``stokestrap analyze stack.tif [--pixel-size UM] --out table.csv|table.h5 [--overlay check.png]``:
D, nu, a per frame, with an optional overlay of the first and last frames to check by eye.

Outputs (README, "Files and exit codes"): checked before any work (folder exists, suffix, not
the input, not there yet unless --overwrite), locked for the whole run (a second ``analyze``
writing the same file is refused with this one's process id), and written to a temporary file
renamed into place, so that each is complete or absent, even after a kill.
"""
from __future__ import annotations

import argparse
import math
import warnings
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from .stack_options import (add_output_arguments, api_error, check_outputs, check_stack_input, need_roifile,
                            written)

TABLES = (".csv", ".h5", ".hdf5")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("stack", help="TIFF / ImageJ / OME-TIFF stack of fluorescence frames (.nd2, .czi, .lif with stokestrap[formats])")
    p.add_argument("--pixel-size", type=float, default=None, metavar="UM",
                   help="object-space pixel size in um (default: from the file's metadata)")
    p.add_argument("--channel", type=int, default=None, help="channel of a multi-channel file (default 0)")
    p.add_argument("--modes", type=int, default=None, help="Fourier modes of the contour (4..40; default: adapted to the elongation)")
    p.add_argument("--at", default=None, metavar="X,Y",
                   help="follow the vesicle at X,Y um from the image's top-left corner (as Fiji shows positions, "
                        "and as the x, y columns of stokestrap detect); default: the largest ring of the first frame")
    add_output_arguments(p, "the first and last frames with their measured contours", "each frame's contour")


def interrupted(args: argparse.Namespace) -> str:
    return (f"nothing was written ({args.out} is written only when every frame is measured, and an older "
            f"{Path(args.out).name} is left as it was); run the same command again")


def write_table(table, out: Path) -> None:
    """CSV, or HDF5 with one dataset per column under /table and the attrs as attributes, written
    to a temporary file beside ``out`` and renamed onto it (complete or absent)."""
    from bisolver import files
    atomic_write = files.atomic_write
    hdf5_attribute = files.hdf5_attribute

    with atomic_write(out) as tmp:
        if out.suffix.lower() == ".csv":
            table.to_csv(tmp, index=False)
            return
        import h5py

        with h5py.File(tmp, "w") as h:
            g = h.create_group("table")
            for col in table.columns:
                v = table[col].to_numpy()
                if v.dtype == object:
                    g.create_dataset(col, data=np.array([str(s) for s in v], dtype=h5py.string_dtype()))
                else:
                    g.create_dataset(col, data=v)
            for k, v in table.attrs.items():
                if isinstance(v, list) and all(isinstance(x, str) for x in v):
                    h.attrs[k] = "\n".join(v)
                else:
                    h.attrs[k] = hdf5_attribute(v)


def _write_overlay(args, table, path: Path) -> None:
    """First and last frame side by side with their contours (green) and centroids (red)."""
    from bisolver import files
    atomic_write = files.atomic_write

    from stokestrap.imaging.analyze import FIELD_TRACK_SETTINGS, field_seed
    from stokestrap.imaging.measure import measure
    from stokestrap.imaging.overlay import measurement_overlay, save_png
    from stokestrap.imaging.stack import read_stack

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        frames, _ = read_stack(args.stack, channel=args.channel)
    px = table.attrs["pixel_size_um"]
    at = getattr(args, "at_um", None)
    seen = table[np.isfinite(table["x_px"].to_numpy(dtype=float))]
    panels = []
    for i in sorted({0, len(frames) - 1}):
        seed = None
        if at is not None and (table.attrs.get("rings_in_first_frame") or 0) > 1:   # as analyze_stack followed it
            where = (at[0] / px - 0.5, at[1] / px - 0.5) if i == 0 or not len(seen) else \
                (seen["x_px"].iloc[-1], seen["y_px"].iloc[-1])
            seed = field_seed(frames[i], px, where)
        m = measure(frames[i], px, n_modes=args.modes, previous=seed,
                    settings=None if seed is None else FIELD_TRACK_SETTINGS)
        panels.append(measurement_overlay(frames[i], m, px))
    with atomic_write(path) as tmp:
        save_png(tmp, np.hstack(panels))


def parse_at(text: str) -> tuple[float, float]:
    """``--at X,Y`` as two finite numbers (um)."""
    parts = str(text).split(",")
    try:
        x, y = (float(v) for v in parts)
    except ValueError:
        raise ValueError(f"--at: must be X,Y in um (two numbers and a comma, e.g. --at 120.5,88), got {text!r}"[:200]) from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"--at: must be finite numbers (um), got {text!r}"[:200])
    return x, y


def _check(args: argparse.Namespace) -> list[Path]:
    """Every check that needs no frame measured; the outputs to write."""
    src = check_stack_input(args)
    if args.modes is not None and not 4 <= args.modes <= 40:
        raise ValueError(f"--modes: must be in [4, 40], got {args.modes}")
    if args.at is not None:
        args.at_um = parse_at(args.at)
    outs = [("--out", Path(args.out), TABLES)]
    if args.overlay:
        outs.append(("--overlay", Path(args.overlay), (".png",)))
    if args.rois:
        outs.append(("--rois", Path(args.rois), (".zip",)))
    paths = check_outputs(src, outs, args.overwrite)
    if args.rois:
        need_roifile()
    return paths


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from .detect import save_rois

    from bisolver import files
    WriteLock = files.WriteLock

    from stokestrap.imaging.analyze import analyze_stack

    outputs = _check(args)
    out = outputs[0]

    def bar(it):
        return tqdm(it, desc="analyze", unit="frame", disable=args.no_progress, leave=False)

    with ExitStack() as held:
        for path in outputs:   # one writer per output, from before the work to the rename
            held.enter_context(WriteLock(path))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)     # printed below from the table
                contours: list = []
                table = analyze_stack(args.stack, pixel_size_um=args.pixel_size, channel=args.channel,
                                      n_modes=args.modes, progress=bar, at_um=getattr(args, "at_um", None),
                                      contours=contours)
        except ValueError as exc:
            raise api_error(exc) from None
        except OSError as exc:
            raise ValueError(f"stack: cannot read {args.stack} ({exc})") from None
        with written("--out", out):
            write_table(table, out)
        if args.overlay:
            with written("--overlay", args.overlay):
                _write_overlay(args, table, Path(args.overlay))
        if args.rois:
            save_rois(Path(args.rois), contours, [f"f{f:04d}" for f in table["frame"]], table, None)
    ok = table[table["ok"]]
    for w in table.attrs.get("warnings", []):
        print(f"warning: {w}")
    rings = table.attrs.get("rings_in_first_frame")
    if rings and rings > 1:
        seen = table[np.isfinite(table["x_px"])]
        followed = seen.iloc[0] if len(seen) else None
        where = ("" if followed is None else f"the one at x = {followed.x:.1f}, y = {followed.y:.1f} um from the "
                 "top-left corner, ")
        how = "chosen by --at" if getattr(args, "at_um", None) else "the largest ring"
        if followed is not None and not followed.ok:
            how += f" (not ok: {followed.flags}; in a crowded field stokestrap detect measures touching vesicles)"
        print(f"note: the first frame is a field of {rings} vesicles; following {where}{how}. Choose another with "
              f"--at X,Y, or measure them all with stokestrap detect")
    if len(ok):
        print(f"analyze: {len(table)} frames of {args.stack}, {len(ok)} ok; D {ok['D'].mean():+.4f} "
              f"(sd {ok['D'].std(ddof=0):.4f}), nu {ok['nu'].mean():.4f}, a {ok['a_um'].mean():.2f} um; "
              f"pixel {table.attrs['pixel_size_um']:.4g} um; wrote {out}")
    else:
        print(f"analyze: {len(table)} frames of {args.stack}, none ok (flags: "
              f"{', '.join(sorted(set(table['flags'])))}); wrote {out}")
    return 0
