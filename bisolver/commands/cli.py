"""``bisolver`` command line: a thin dispatcher; each subcommand lives in ``bisolver.commands``.

A subcommand module defines ``add_arguments(parser)`` and ``run(args) -> int``. Bad input is
reported as ``bisolver <cmd>: error: <parameter>: <reason>`` with exit code 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# subcommand -> (module under bisolver.commands, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "shape": ("shape", "build, relax and describe an equilibrium vesicle; write its mesh"),
    "run": ("run", "simulate a vesicle in LAOE or planar extension; write HDF5"),
    "sweep": ("sweep", "phase diagram over a (Ca, De) grid"),
    "plot": ("plot", "plot a trajectory file"),
    "accuracy": ("accuracy", "accuracy-versus-cost study of the solver"),
}


class CLIError(ValueError):
    """Bad command-line input; the message names the parameter."""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bisolver", description="bisolver: boundary-integral vesicle solver (non-dimensional units).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    available = {}
    for name, (mod_name, help_text) in COMMANDS.items():
        try:
            mod = importlib.import_module(f"bisolver.commands.{mod_name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"bisolver.commands.{mod_name}":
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
        print(f"bisolver {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
