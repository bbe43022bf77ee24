"""``bisolver export run.h5 --out run.xdmf``: the shape history of a run for ParaView.

Writes an XDMF time series (``run.xdmf`` plus its arrays in ``run.xdmf.h5``): open the .xdmf
in ParaView (reader "Xdmf3 Reader"), press play, and the vesicle deforms through the run's
snapshots; point data ``displacement`` (from the first snapshot) colours it.
"""
from __future__ import annotations

import argparse
from pathlib import Path


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", help="run file (HDF5) written by bisolver run or bisolver.simulate(output=...)")
    p.add_argument("--out", required=True, help="XDMF file to write (.xdmf); its arrays go beside it in <out>.h5")
    p.add_argument("--overwrite", action="store_true", help="replace existing --out files")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    import h5py

    from ..dynamics.snapshots import iter_snapshots, write_xdmf
    from ..files import OutputError, check_output_path, same_file

    src = Path(args.path)
    if not src.is_file():
        raise ValueError(f"path: no such file {src}")
    out = check_output_path(args.out, "--out", overwrite=args.overwrite, suffixes=(".xdmf",))
    heavy = out.with_name(out.name + ".h5")
    check_output_path(heavy, "--out", overwrite=args.overwrite)
    for target in (out, heavy):
        if target.exists() and same_file(target, src):
            raise OutputError(f"--out: {target} is the input run file")
    try:
        with h5py.File(src, "r") as h:
            snaps = list(iter_snapshots(h))
            attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in h.attrs.items()}
    except OSError as exc:
        raise ValueError(f"path: {src} is not an HDF5 run file ({exc})") from None
    if not snaps:
        raise ValueError(f"path: {src} holds no shape snapshots (run it with --snapshot-every)")

    def bar(items):
        from tqdm.auto import tqdm
        return tqdm(items, desc="export", unit="shape", disable=args.no_progress, leave=False)

    write_xdmf(snaps, out, {k: attrs[k] for k in ("nu", "Ca", "De", "lam", "level") if k in attrs}, progress=bar)
    print(f"export: {len(snaps)} shapes, t = {snaps[0].t:.4g}..{snaps[-1].t:.4g} -> {out} (+ {heavy.name}); "
          f"open {out.name} in ParaView and press play")
    return 0
