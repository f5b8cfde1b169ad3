"""The command line: the only place that prints, reads the keyboard or picks exit codes.

Each sub-command lives in its own module with ``register(subparsers)``; the module's handler
returns the exit code. Exit codes: 0 success, 1 a run or check that found problems, 2 bad
input or bad usage, 130 interrupted (Ctrl-C, SIGINT), 143 terminated (SIGTERM).

SIGTERM is handled like Ctrl-C: it raises :class:`Terminated` (a KeyboardInterrupt) in the main
thread, so every ``finally`` runs (temporary files removed, the terminal restored) and the
command exits without a traceback. The sub-commands are imported inside :func:`main`, under
the same handler, so an interrupt during the first second (the imports) is clean too.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import signal
import sys
from collections.abc import Sequence
from types import FrameType

from robomove import __version__

# Modules under robomove.cli that provide sub-commands, in the order `--help` lists them.
COMMAND_MODULES: tuple[str, ...] = ("lang", "run", "verify", "view", "bench", "demo")


EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143


class Terminated(KeyboardInterrupt):
    """Raised in the main thread when the process receives SIGTERM."""


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise Terminated


def _install_signal_handlers() -> None:
    """SIGTERM raises Terminated; SIGINT keeps Python's KeyboardInterrupt (outside the main
    thread, as in tests that call main from a worker, nothing is installed)."""
    with contextlib.suppress(ValueError):
        signal.signal(signal.SIGTERM, _on_sigterm)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="robomove",
        description="Plan, check and animate many square robots in a non-rectangular workspace.",
    )
    parser.add_argument("--version", action="version", version=f"robomove {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"robomove.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"robomove.cli.{name}":
                continue  # that command is not built yet
            raise
        module.register(sub)
    return parser


def _subcommand_parser(
    parser: argparse.ArgumentParser, command: str | None
) -> argparse.ArgumentParser | None:
    """The parser of sub-command `command`, when there is one."""
    if command is None:
        return None
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            found = action.choices.get(command)
            return found if isinstance(found, argparse.ArgumentParser) else None
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``robomove`` console script and ``python -m robomove``."""
    _install_signal_handlers()
    try:
        return _main(argv)
    except Terminated:
        _say("terminated")
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        _say("interrupted")
        return EXIT_INTERRUPTED
    except MemoryError:
        # the limits (robomove.limits) refuse what cannot fit; this is the last line
        _say("error: out of memory (lower the input's size, or the limits of docs/language.md)")
        return EXIT_BAD_INPUT
    except RecursionError:
        _say("error: the input is nested too deeply")
        return EXIT_BAD_INPUT


def _say(text: str) -> None:
    with contextlib.suppress(OSError, ValueError):
        print(text, file=sys.stderr)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:
        # report an unknown option with the sub-command's own usage line, not the top level's
        sub = _subcommand_parser(parser, getattr(args, "command", None))
        (sub or parser).error(f"unrecognized arguments: {' '.join(extra)}")
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        code: int = handler(args)
    except BrokenPipeError:
        return 1
    return code
