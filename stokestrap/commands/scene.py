"""``stokestrap scene --schema`` | ``stokestrap scene scene.toml``: the JSON Schema of a scene file
(sections, keys, types, ranges, units, choices, defaults), or one scene file checked and printed
as JSON with every default filled in and its derived SI and dimensionless values.

A scene file with problems exits 2 listing every one, each naming its key and what is allowed.
Nothing is written.
"""
from __future__ import annotations

import argparse
import json

from bisolver import CLIError


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scene", nargs="?", default=None, help="scene TOML file to check (see data/scenes/)")
    p.add_argument("--schema", action="store_true", help="print the JSON Schema of a scene file instead")
    p.add_argument("--indent", type=int, default=2, help="JSON indentation (spaces)")
    p.add_argument("--no-progress", action="store_true",
                   help="accepted as by every command (scene is quick and shows no progress bar)")


def run(args: argparse.Namespace) -> int:
    from ..scene import Scene, scene_schema

    if not 0 <= args.indent <= 8:
        raise CLIError(f"--indent: must be in 0..8 spaces, got {args.indent}")
    if args.schema == (args.scene is not None):
        raise CLIError("scene: give a scene file to check, or --schema (not both)")
    if args.schema:
        print(json.dumps(scene_schema(), indent=args.indent))
        return 0
    s = Scene.from_toml(args.scene)
    derived = {"Ca": s.Ca, "De": s.De, "eps0_per_s": s.eps0_per_s, "period_s": s.period_s,
               "duration_s": s.duration_s, "bending_time_s": s.bending_time_s}
    print(json.dumps({"scene": s.to_dict(), "derived": derived}, indent=args.indent))
    return 0
