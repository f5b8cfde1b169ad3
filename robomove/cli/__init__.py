"""The command line: the only place that prints, reads the keyboard or picks exit codes.

Each sub-command lives in its own module with ``register(subparsers)``; the module's handler
returns the exit code. Exit codes: 0 success, 1 a run or check that found problems, 2 bad
input or bad usage.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from robomove import __version__

# Modules under robomove.cli that provide sub-commands, in the order `--help` lists them.
COMMAND_MODULES: tuple[str, ...] = ("lang", "run", "verify", "view", "bench", "demo")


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
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    return code
