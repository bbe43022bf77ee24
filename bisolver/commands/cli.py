"""``bisolver`` command line: a thin dispatcher; each subcommand lives in ``bisolver.commands``.

A subcommand module defines ``add_arguments(parser)`` and ``run(args) -> int``. Bad input is
reported as ``bisolver <cmd>: error: <parameter>: <reason>`` with exit code 2.
"""
from __future__ import annotations

import sys

from ..subcommands import run_subcommands

# subcommand -> (module under bisolver.commands, one-line help)
COMMANDS: dict[str, tuple[str, str]] = {
    "shape": ("shape", "build, relax and describe an equilibrium vesicle; write its mesh"),
    "run": ("run", "simulate a vesicle in LAOE or planar extension; write HDF5"),
    "sweep": ("sweep", "phase diagram over a (Ca, De) grid"),
    "plot": ("plot", "plot a trajectory file"),
    "export": ("export", "write a run's shape history as an XDMF time series for ParaView"),
    "accuracy": ("accuracy", "accuracy-versus-cost study of the solver"),
}


def main(argv: list[str] | None = None) -> int:
    return run_subcommands("bisolver", "bisolver: boundary-integral vesicle solver (non-dimensional units).", "bisolver.commands", COMMANDS, argv)


if __name__ == "__main__":
    sys.exit(main())
