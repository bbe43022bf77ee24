"""``stokestrap analyze stack.tif [--pixel-size UM] --out table.csv|table.h5 [--overlay check.png]``:
D, nu, a per frame, with an optional overlay of the first and last frames to check by eye."""
from __future__ import annotations

import argparse
import math
import warnings
from pathlib import Path

import numpy as np


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("stack", help="TIFF / ImageJ / OME-TIFF stack of fluorescence frames")
    p.add_argument("--pixel-size", type=float, default=None, metavar="UM",
                   help="object-space pixel size in um (default: from the file's metadata)")
    p.add_argument("--channel", type=int, default=None, help="channel of a multi-channel file (default 0)")
    p.add_argument("--modes", type=int, default=None, help="Fourier modes of the contour (4..40; default: adapted to the elongation)")
    p.add_argument("--out", required=True, help="output table: .csv, or .h5/.hdf5 (one dataset per column)")
    p.add_argument("--overlay", default=None, metavar="PNG",
                   help="also write the first and last frames with their measured contours (PNG)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def write_table(table, out: Path) -> None:
    """CSV, or HDF5 with one dataset per column under /table and the attrs as attributes."""
    if out.suffix.lower() == ".csv":
        table.to_csv(out, index=False)
        return
    import h5py

    with h5py.File(out, "w") as h:
        g = h.create_group("table")
        for col in table.columns:
            v = table[col].to_numpy()
            if v.dtype == object:
                g.create_dataset(col, data=np.array([str(s) for s in v], dtype=h5py.string_dtype()))
            else:
                g.create_dataset(col, data=v)
        for k, v in table.attrs.items():
            h.attrs[k] = "\n".join(v) if isinstance(v, list) else v


def _write_overlay(args, table, path: Path) -> None:
    """First and last frame side by side with their contours (green) and centroids (red)."""
    from stokestrap.imaging.measure import measure
    from stokestrap.imaging.overlay import measurement_overlay, save_png
    from stokestrap.imaging.stack import read_stack

    if path.suffix.lower() != ".png":
        raise ValueError(f"--overlay: must end in .png, got {str(path)!r}")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        frames, _ = read_stack(args.stack, channel=args.channel)
    px = table.attrs["pixel_size_um"]
    panels = []
    for i in sorted({0, len(frames) - 1}):
        m = measure(frames[i], px, n_modes=args.modes)
        panels.append(measurement_overlay(frames[i], m, px))
    save_png(path, np.hstack(panels))


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from stokestrap.imaging.analyze import analyze_stack

    out = Path(args.out)
    if out.suffix.lower() not in (".csv", ".h5", ".hdf5"):
        raise ValueError(f"--out: must end in .csv, .h5 or .hdf5, got {args.out!r}")
    if not out.parent.exists():
        raise ValueError(f"--out: directory does not exist: {out.parent}")
    if args.pixel_size is not None and not (math.isfinite(args.pixel_size) and args.pixel_size > 0):
        raise ValueError(f"--pixel-size: must be a number > 0 (um), got {args.pixel_size}")
    if args.overlay and Path(args.overlay).suffix.lower() != ".png":
        raise ValueError(f"--overlay: must end in .png, got {args.overlay!r}")
    if args.modes is not None and not 4 <= args.modes <= 40:
        raise ValueError(f"--modes: must be in [4, 40], got {args.modes}")

    def bar(it):
        return tqdm(it, desc="analyze", unit="frame", disable=args.no_progress, leave=False)

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)     # printed below from the table
            table = analyze_stack(args.stack, pixel_size_um=args.pixel_size, channel=args.channel,
                                  n_modes=args.modes, progress=bar)
    except ValueError as exc:
        msg = str(exc)
        if msg.startswith("path:"):
            msg = "stack:" + msg[5:]
        elif msg.startswith("pixel_size_um:"):
            msg = "--pixel-size:" + msg[14:]
        elif msg.startswith("channel:"):
            msg = "--channel:" + msg[8:]
        raise ValueError(msg) from None
    write_table(table, out)
    if args.overlay:
        _write_overlay(args, table, Path(args.overlay))
    ok = table[table["ok"]]
    for w in table.attrs.get("warnings", []):
        print(f"warning: {w}")
    if len(ok):
        print(f"analyze: {len(table)} frames of {args.stack}, {len(ok)} ok; D {ok['D'].mean():+.4f} "
              f"(sd {ok['D'].std(ddof=0):.4f}), nu {ok['nu'].mean():.4f}, a {ok['a_um'].mean():.2f} um; "
              f"pixel {table.attrs['pixel_size_um']:.4g} um; wrote {out}")
    else:
        print(f"analyze: {len(table)} frames of {args.stack}, none ok (flags: "
              f"{', '.join(sorted(set(table['flags'])))}); wrote {out}")
    return 0
