"""``robomove check FILE...`` and ``robomove fmt FILE... [--check | --write]``.

Exit codes: 0 when every file is fine, 1 when any file is invalid (or, with ``fmt --check``,
not formatted), 2 for bad usage (a file that does not exist, ``--write`` on standard input).
``-`` reads standard input.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from robomove.cli._common import EXIT_BAD_INPUT, EXIT_OK, EXIT_PROBLEMS, read_input, report_error
from robomove.errors import RobomoveError, printable
from robomove.fileio import atomic_write_text

if TYPE_CHECKING:
    from robomove.model import Scenario


def register(subparsers: Any) -> None:
    """Add the ``check`` and ``fmt`` sub-commands."""
    p = subparsers.add_parser(
        "check",
        help="check .rmv scenario files",
        description="Parse and check scenario files; print a one-line summary of each valid "
        "one. Exit 0 if all are valid, 1 if any is not, 2 for bad usage.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="a .rmv file, or - for stdin")
    p.set_defaults(handler=run_check)

    f = subparsers.add_parser(
        "fmt",
        help="format .rmv scenario files",
        description="Print the canonical form of scenario files (comments kept). With --check, "
        "exit 1 if a file is not formatted; with --write, rewrite the files in place.",
    )
    f.add_argument("files", nargs="+", metavar="FILE", help="a .rmv file, or - for stdin")
    mode = f.add_mutually_exclusive_group()
    mode.add_argument("--check", action="store_true", help="only report files that would change")
    mode.add_argument("--write", action="store_true", help="rewrite the files (atomically)")
    f.set_defaults(handler=run_fmt)


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def summary(s: Scenario) -> str:
    """``3 robots (1 added later), 5 walls, 1 block, 2 events``."""
    from robomove.model import AddBlock, AddRobot, AddWall

    added_robots = sum(isinstance(e.action, AddRobot) for e in s.events)
    added_walls = sum(isinstance(e.action, AddWall) for e in s.events)
    added_blocks = sum(isinstance(e.action, AddBlock) for e in s.events)
    robots = _plural(len(s.robots) + added_robots, "robot")
    if added_robots:
        robots += f" ({added_robots} added later)"
    parts = [robots, _plural(len(s.walls) + added_walls, "wall")]
    if s.blocks or added_blocks:
        parts.append(_plural(len(s.blocks) + added_blocks, "block"))
    parts.append(_plural(len(s.events), "event"))
    return ", ".join(parts)


def _missing(files: list[str]) -> bool:
    """Report files that do not exist (bad usage); True if there was any."""
    bad = False
    for name in files:
        if name != "-" and not Path(name).is_file():
            what = "is a folder, not a file" if Path(name).is_dir() else "no such file"
            print(f"error: {name}: {what}", file=sys.stderr)
            bad = True
    return bad


def _stdin_twice(files: list[str]) -> bool:
    """Report (and say True) when standard input is named more than once."""
    if files.count("-") > 1:
        print("error: '-' (standard input) can be given only once", file=sys.stderr)
        return True
    return False


def run_check(args: argparse.Namespace) -> int:
    files: list[str] = args.files
    if _stdin_twice(files) or _missing(files):
        return EXIT_BAD_INPUT
    from robomove import dsl  # the parser (lark, numpy): imported when a file is checked

    code = EXIT_OK
    for name in files:
        try:
            display, text = read_input(name)
            scenario = dsl.parse(text, file=display)
        except RobomoveError as exc:
            report_error(exc)
            code = EXIT_PROBLEMS
            continue
        print(f"{printable(display)}: ok: {summary(scenario)}")
    return code


def run_fmt(args: argparse.Namespace) -> int:
    files: list[str] = args.files
    if _stdin_twice(files):
        return EXIT_BAD_INPUT
    if args.write and "-" in files:
        print("error: --write cannot rewrite standard input", file=sys.stderr)
        return EXIT_BAD_INPUT
    if _missing(files):
        return EXIT_BAD_INPUT
    from robomove import fmt  # the parser (lark, numpy): imported when a file is formatted

    code = EXIT_OK
    changed = 0
    for name in files:
        try:
            display, text = read_input(name)
            formatted = fmt.format_text(text, file=display)
        except RobomoveError as exc:
            report_error(exc)
            code = EXIT_PROBLEMS
            continue
        if args.check:
            if formatted != text:
                print(f"would reformat {display}", file=sys.stderr)
                changed += 1
                code = EXIT_PROBLEMS
        elif args.write:
            if formatted != text:
                try:
                    atomic_write_text(name, formatted)
                except OSError as exc:
                    print(f"error: {name}: cannot write: {exc.strerror}", file=sys.stderr)
                    code = EXIT_PROBLEMS
                    continue
                print(f"reformatted {display}", file=sys.stderr)
                changed += 1
        elif sys.stdout.isatty():
            # on a terminal, comments and strings show control characters as escapes
            sys.stdout.write("\n".join(printable(line) for line in formatted.split("\n")))
        else:
            sys.stdout.write(formatted)
    if args.check and changed:
        print(f"{_plural(changed, 'file')} would be reformatted", file=sys.stderr)
    return code
