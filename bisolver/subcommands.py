"""A command line of subcommands, one module each (``add_arguments(parser)``, ``run(args) -> int``,
optionally ``interrupted(args) -> str``: what an interrupted run kept and how to continue).

Both ``bisolver`` and ``stokestrap`` are built this way, with one set of exit codes (README):
0 done; 2 bad input, reported as ``<prog> <cmd>: error: <parameter>: <reason>``; 3 a
simulation that stopped for a numerical reason (the command says what it kept); 130 Ctrl-C
and 143 SIGTERM, with a one-line note of what was kept, never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys


class CLIError(ValueError):
    """Bad command-line input; the message names the parameter."""


class Terminated(BaseException):
    """SIGTERM, raised in the main thread so that ``finally`` blocks close what is open."""


def _raise_terminated(signum, frame):   # noqa: ARG001 (signal handler signature)
    raise Terminated()


_swallowed: list[BaseException] = []   # an interruption that CPython ignored (raised inside a weakref callback or __del__)


def _raise_swallowed(signum, frame):   # noqa: ARG001
    if _swallowed:
        raise _swallowed.pop()


def _catch_swallowed(previous_hook):
    """sys.unraisablehook that re-raises a swallowed interruption 10 ms later, from SIGALRM."""
    def hook(unraisable):
        if isinstance(unraisable.exc_value, (KeyboardInterrupt, Terminated)):
            _swallowed.append(unraisable.exc_value)
            signal.setitimer(signal.ITIMER_REAL, 0.01)
        else:
            previous_hook(unraisable)
    return hook


class _Parser(argparse.ArgumentParser):
    """argparse's own errors ("invalid int value: '999...'") with the value cut short too."""

    def error(self, message: str):
        super().error(_short(message, 300))


class HelpFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless the text already names it (a flag's
    default, off, goes without saying; a default of None reads "none")."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (not action.option_strings or action.required or action.default is argparse.SUPPRESS
                or isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction,
                                       argparse._HelpAction, argparse._VersionAction))
                or "default" in text.lower()):
            return text
        shown = "none" if action.default is None else "%(default)s"
        return f"{text} (default: {shown})" if text else f"default: {shown}"


def headless_backend() -> None:
    """A command draws into files: matplotlib's Agg backend, unless MPLBACKEND says otherwise or
    matplotlib is already imported (a caller's own backend, e.g. a notebook's, is left alone)."""
    if "matplotlib" not in sys.modules:
        os.environ.setdefault("MPLBACKEND", "Agg")


def run_subcommands(prog: str, description: str, package: str, commands: dict[str, tuple[str, str]],
                    argv: list[str] | None = None) -> int:
    """Parse argv for one of ``commands`` ({name: (module under package, one-line help)}) and run it.

    A subcommand module that does not exist is left out of the parser; a ValueError or
    TypeError from its ``run`` is bad input (usage and message on stderr, exit code 2)."""
    parser = _Parser(prog=prog, description=description, formatter_class=HelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    available = {}
    for name, (mod_name, help_text) in commands.items():
        try:
            mod = importlib.import_module(f"{package}.{mod_name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"{package}.{mod_name}":
                continue  # not built yet
            raise
        p = sub.add_parser(name, help=help_text, description=help_text, formatter_class=HelpFormatter)
        mod.add_arguments(p)
        available[name] = (mod, p)
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    mod, p = available[args.command]
    headless_backend()
    previous = signal.signal(signal.SIGTERM, _raise_terminated), signal.signal(signal.SIGALRM, _raise_swallowed)
    previous_hook, sys.unraisablehook = sys.unraisablehook, _catch_swallowed(sys.unraisablehook)
    try:
        return int(mod.run(args) or 0)
    except (CLIError, ValueError, TypeError) as exc:
        p.print_usage(sys.stderr)
        print(f"{prog} {args.command}: error: {_short(exc)}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, Terminated, SystemError) as exc:
        signal_exc = _interruption(exc)
        if signal_exc is None:
            raise
        note = mod.interrupted(args) if hasattr(mod, "interrupted") else "nothing is left half-written"
        what = "interrupted (Ctrl-C)" if isinstance(signal_exc, KeyboardInterrupt) else "terminated (SIGTERM)"
        print(f"{prog} {args.command}: {what}; {note}", file=sys.stderr)
        return 130 if isinstance(signal_exc, KeyboardInterrupt) else 143
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGTERM, previous[0])
        signal.signal(signal.SIGALRM, previous[1])
        sys.unraisablehook = previous_hook
        _swallowed.clear()


def _interruption(exc: BaseException | None) -> BaseException | None:
    """The KeyboardInterrupt or Terminated behind exc: a signal that arrives while a compiled
    (numba) function runs surfaces as a SystemError caused by it."""
    seen = 0
    while exc is not None and seen < 10:
        if isinstance(exc, (KeyboardInterrupt, Terminated)):
            return exc
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return None


def _short(exc: BaseException, limit: int = 400, max_lines: int = 25) -> str:
    """The message, each line cut to ``limit`` characters and at most ``max_lines`` lines (a huge
    value must not fill the terminal; a list of problems, e.g. a scene file's, keeps one line each)."""
    lines = str(exc).splitlines() or [""]
    cut = [s if len(s) <= limit else s[:limit] + f" ... ({len(s) - limit} more characters)" for s in lines[:max_lines]]
    if len(lines) > max_lines:
        cut.append(f"... ({len(lines) - max_lines} more lines)")
    return "\n".join(cut)
