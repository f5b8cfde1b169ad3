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
command runs. tests/test_cli_run.py checks that the lines equal what the modules register.
A command module imports at its top only what its parser needs (argparse, robomove.cli._common,
robomove.errors, robomove.model): `robomove COMMAND --help` and ``--version`` answer without
the parser, the planners, numpy, rich or pillow (tests/test_cli_help.py)."""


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
    _version_everywhere(sub)
    return parser


def _version_everywhere(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    """Give every registered sub-command a ``--version`` too (``robomove run --version``)."""
    for command in sub.choices.values():
        if command.add_help:
            command.add_argument("--version", action="version", version=f"robomove {__version__}")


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
    except BrokenPipeError:
        return 1
    return code
