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

COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("check", "lang", "check .rmv scenario files"),
    ("fmt", "lang", "format .rmv scenario files"),
    ("run", "run", "simulate a scenario and check the result"),
    ("verify", "verify", "check a saved trajectory against its scenario"),
    ("play", "view", "plan a scenario and watch it in the terminal"),
    ("report", "view", "write a GIF, a summary picture and a markdown report of a run"),
    ("import", "bench", "turn a MovingAI .map (and .scen) into a .rmv scenario"),
    ("bench", "bench", "run planners on MovingAI instances: table, CSV, solutions, plot"),
    ("demo", "demo", "play the paper's scenario and write its report into ./report/"),
)
"""Every sub-command, in the order `--help` lists them: its name, the module under
robomove.cli that registers it (``register(subparsers)``) and its one-line help. The top-level
help is built from this table alone, so ``robomove --help`` and ``--version`` import no
command module (and no planner, numpy or rich); a command's module is imported only when that
command runs. tests/test_cli_run.py checks that the lines equal what the modules register."""


def build_parser(command: str | None = None, *, every: bool = True) -> argparse.ArgumentParser:
    """The parser. With `every`, each command module registers its commands; otherwise only
    the module of `command` does and the other commands are named by their help line."""
    parser = argparse.ArgumentParser(
        prog="robomove",
        description="Plan, check and animate many square robots in a non-rectangular workspace.",
    )
    parser.add_argument("--version", action="version", version=f"robomove {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    wanted = {m for name, m, _help in COMMANDS if every or name == command}
    done: set[str] = set()
    for name, module, help_line in COMMANDS:
        if module not in wanted:
            sub.add_parser(name, help=help_line, add_help=False)
        elif module not in done:
            done.add(module)
            importlib.import_module(f"robomove.cli.{module}").register(sub)
    return parser


def _command_in(argv: Sequence[str]) -> str | None:
    """The sub-command `argv` asks for: its first word that is not an option."""
    return next((a for a in argv if not a.startswith("-")), None)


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
    words = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(_command_in(words), every=False)
    args, extra = parser.parse_known_args(words)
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
