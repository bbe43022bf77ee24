"""``stokestrap`` command line: a thin dispatcher; each subcommand lives in ``stokestrap.commands``.

A subcommand module defines ``add_arguments(parser)`` and ``run(args) -> int``. Bad input is
reported as ``stokestrap <cmd>: error: <parameter>: <reason>`` with exit code 2.
"""
from __future__ import annotations

import sys

from bisolver import run_subcommands

# subcommand -> (module under stokestrap.commands, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "the README's main job: a virtual experiment on built-in defaults"),
    "experiment": ("experiment", "run a closed-loop virtual experiment from a scene TOML"),
    "scene": ("scene", "check a scene TOML (every problem at once) and print it, or print the scene JSON Schema"),
    "analyze": ("analyze", "measure D, nu and a in every frame of a microscopy stack"),
    "detect": ("detect", "every vesicle of a field (and of every frame of a field stack): centre, radius, D, nu, a"),
    "flicker": ("flicker", "bending rigidity and tension of one vesicle from its contour fluctuations in a time-lapse"),
    "tune": ("tune", "controller tuning study: sweep horizon, weights, period, lag"),
    "trap": ("trap", "closed-loop trap with a point vesicle; print the metrics"),
}


def main(argv: list[str] | None = None) -> int:
    return run_subcommands("stokestrap", "stokestrap: digital twin of the Stokes-trap LAOE experiment (SI units).",
                           "stokestrap.commands", COMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
