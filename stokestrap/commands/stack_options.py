"""Checks shared by the commands that read a stack and write tables (``analyze``, ``detect``):
the input stack and its options, and the output files, all before any frame is read."""
from __future__ import annotations

import argparse
import math
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

Output = tuple[str, Path, tuple[str, ...]]   # (option, path, allowed suffixes)


def add_output_arguments(p: argparse.ArgumentParser, overlay_help: str, contours: str) -> None:
    """--out (a table), --overlay (PNG), --rois (ImageJ ROIs of ``contours``), --overwrite, --no-progress."""
    p.add_argument("--out", required=True, help="output table: .csv, or .h5/.hdf5 (one dataset per column)")
    p.add_argument("--overlay", default=None, metavar="PNG", help=f"also write {overlay_help} (PNG; default: none)")
    p.add_argument("--rois", default=None, metavar="ZIP",
                   help=f"also write {contours} as an ImageJ ROI (a .zip Fiji's ROI Manager opens; needs roifile; "
                        "default: none)")
    p.add_argument("--overwrite", action="store_true", help="replace existing --out / --overlay / --rois files")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def check_stack_input(args: argparse.Namespace) -> Path:
    """The stack exists and is readable; --pixel-size (um) > 0 and --channel >= 0 when given."""
    src = Path(args.stack)
    if not src.is_file():
        raise ValueError(f"stack: no such file: {str(src)[:300]}")
    if not os.access(src, os.R_OK):
        raise ValueError(f"stack: {src} is not readable (permissions)")
    if args.pixel_size is not None and not (math.isfinite(args.pixel_size) and args.pixel_size > 0):
        raise ValueError(f"--pixel-size: must be a number > 0 (um), got {args.pixel_size}")
    if args.channel is not None and args.channel < 0:
        raise ValueError(f"--channel: must be an integer >= 0, got {args.channel}")
    return src


def check_outputs(src: Path, outs: list[Output], overwrite: bool) -> list[Path]:
    """Each output may be written (``bisolver.files.check_output_path``), none is the input
    stack, no two are the same file; returns their paths."""
    from bisolver import files
    for option, path, suffixes in outs:
        if path.exists() and files.same_file(path, src):    # before "exists": the input is never replaced
            raise ValueError(f"{option}: {path} is the input stack; write the output elsewhere")
        files.check_output_path(path, option, overwrite=overwrite, suffixes=suffixes)
    for i, (oa, pa, _) in enumerate(outs):
        for ob, pb, _ in outs[i + 1:]:
            if pa.exists() and pb.exists() and files.same_file(pa, pb) or pa.resolve() == pb.resolve():
                raise ValueError(f"{ob}: {pb} is also {oa}")
    return [path for _, path, _ in outs]


def need_roifile() -> None:
    """--rois without roifile: refused before any work."""
    try:
        import roifile  # noqa: F401
    except ImportError:
        raise ValueError("--rois: writing ImageJ ROIs needs roifile: pip install 'stokestrap[rois]'") from None


API_TO_OPTION = (("path:", "stack:"), ("pixel_size_um:", "--pixel-size:"), ("channel:", "--channel:"),
                 ("at_um:", "--at:"), ("min_radius_um, max_radius_um:", "--min-radius:"),
                 ("min_radius_um:", "--min-radius:"), ("max_radius_um:", "--max-radius:"),
                 ("search_range_um:", "--search-range:"), ("memory:", "--memory:"))


def api_error(exc: ValueError) -> ValueError:
    """The library's message with the parameter renamed to the option that sets it."""
    msg = str(exc)
    for api, cli in API_TO_OPTION:
        if msg.startswith(api):
            return ValueError(cli + msg[len(api):])
    return ValueError(msg)


@contextmanager
def written(option: str, path: str | Path) -> Iterator[None]:
    """An OSError while writing ``path`` as the ValueError "<option>: cannot write <path> (...)"."""
    try:
        yield
    except OSError as exc:
        raise ValueError(f"{option}: cannot write {path} ({exc})") from None
