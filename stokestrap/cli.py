"""``stokestrap`` command line: a thin dispatcher; each subcommand lives in ``stokestrap.commands``.

A subcommand module defines ``add_arguments(parser)`` and ``run(args) -> int``. Bad input is
reported as ``stokestrap <cmd>: error: <parameter>: <reason>`` with exit code 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> (module under stokestrap.commands, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("demo", "the README's main job: a virtual experiment on built-in defaults"),
    "experiment": ("experiment", "run a closed-loop virtual experiment from a scene TOML"),
    "analyze": ("analyze", "measure D, nu and a in every frame of a microscopy stack"),
    "tune": ("tune", "controller tuning study: sweep horizon, weights, period, lag"),
    "trap": ("trap", "closed-loop trap with a point vesicle; print the metrics"),
}


class CLIError(ValueError):
    """Bad command-line input; the message names the parameter."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="stokestrap", description="stokestrap: digital twin of the Stokes-trap LAOE experiment (SI units).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    available = {}
    for name, (mod_name, help_text) in COMMANDS.items():
        try:
            mod = importlib.import_module(f"stokestrap.commands.{mod_name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"stokestrap.commands.{mod_name}":
                continue  # not built yet
            raise
        p = sub.add_parser(name, help=help_text, description=help_text)
        mod.add_arguments(p)
        available[name] = (mod, p)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    mod, p = available[args.command]
    try:
        return int(mod.run(args) or 0)
    except (CLIError, ValueError, TypeError) as exc:
        p.print_usage(sys.stderr)
        print(f"stokestrap {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
