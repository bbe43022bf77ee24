"""``stokestrap demo``: the README's main job, a closed-loop virtual LAOE experiment on built-in
defaults (the scene of ``stokestrap.demo.DEMO_SCENE``), with its record and figure.

Files and exit codes as ``stokestrap experiment`` (an existing demo.h5 is replaced only with
--overwrite)."""
from __future__ import annotations

import argparse

from .experiment import interrupted  # noqa: F401  (the same record, the same note)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="demo.h5", help="HDF5 record (default demo.h5); figure beside it")
    p.add_argument("--show-scene", action="store_true", help="print the scene as TOML-like text and exit")
    p.add_argument("--overwrite", action="store_true", help="replace an existing record and figure")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..demo import demo_scene
    from .experiment import check_outputs, execute

    scene = demo_scene()
    if args.show_scene:
        for section, values in scene.to_dict().items():
            print(f"[{section}] {values}" if isinstance(values, dict) else f"{section} = {values!r}")
        return 0
    out, png = check_outputs(args.out, None, args.overwrite)
    return execute(scene, out, png, not args.no_progress, "demo")
