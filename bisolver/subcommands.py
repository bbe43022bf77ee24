"""A command line of subcommands, one module each (``add_arguments(parser)``, ``run(args) -> int``).

Both ``bisolver`` and ``stokestrap`` are built this way. Bad input is reported as
``<prog> <cmd>: error: <parameter>: <reason>`` with exit code 2.
"""
from __future__ import annotations

import argparse
import importlib
import sys


class CLIError(ValueError):
    """Bad command-line input; the message names the parameter."""


def run_subcommands(prog: str, description: str, package: str, commands: dict[str, tuple[str, str]],
                    argv: list[str] | None = None) -> int:
    """Parse argv for one of ``commands`` ({name: (module under package, one-line help)}) and run it.

    A subcommand module that does not exist is left out of the parser; a ValueError or
    TypeError from its ``run`` is bad input (usage and message on stderr, exit code 2)."""
    parser = argparse.ArgumentParser(prog=prog, description=description)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    available = {}
    for name, (mod_name, help_text) in commands.items():
        try:
            mod = importlib.import_module(f"{package}.{mod_name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{package}.{mod_name}":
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
        print(f"{prog} {args.command}: error: {exc}", file=sys.stderr)
        return 2
