"""Helpers shared by the sub-commands: reading inputs and reporting errors without tracebacks."""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from robomove.errors import DiagnosticError, RobomoveError, printable
from robomove.fileio import decode_text, read_limited, read_text

if TYPE_CHECKING:
    from rich.text import Text

EXIT_OK = 0
EXIT_PROBLEMS = 1
EXIT_BAD_INPUT = 2


def read_input(path: str) -> tuple[str, str]:
    """Read a text input (``-`` is standard input); return (display name, text).

    Raises RobomoveError with a clear message for a missing, unreadable or binary file.
    """
    if path == "-":
        return "<stdin>", decode_text(read_limited(sys.stdin.buffer, "<stdin>"), "<stdin>")
    p = Path(path)
    if not p.exists():
        raise RobomoveError(f"{path}: no such file")
    if p.is_dir():
        raise RobomoveError(f"{path}: is a folder, not a file")
    return path, read_text(p)


def safe_text(s: object, style: str = "") -> Text:
    """Text from a file (a title, a name) ready for rich: never read as markup, with control
    characters shown as visible escapes (``\\x1b``), so a scenario cannot style, link or
    drive the terminal."""
    from rich.text import Text

    return Text(printable(str(s)), style=style)


def safe_markup(s: object) -> str:
    """Like :func:`safe_text`, as a markup string for rich APIs that take one (a table title
    given as ``str``): the brackets escaped, the control characters made visible."""
    from rich.markup import escape

    return escape(printable(str(s)))


def _parse_number(text: str, what: str) -> float:
    """`text` as a float, or the argparse error naming `what`."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a {what}, got {text!r}") from None


def positive_number(text: str, what: str = "number") -> float:
    """An argparse type: a positive, finite number (`what` names it in the messages)."""
    value = _parse_number(text, what)
    if not value > 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a positive {what}, got {text!r}")
    return value


def non_negative_number(text: str, what: str = "number") -> float:
    """An argparse type: a finite number >= 0 (`what` names it in the messages)."""
    value = _parse_number(text, what)
    if not value >= 0 or not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite {what} of 0 or more, got {text!r}")
    return value


class NumberIn:
    """An argparse type: a finite number in [low, high] (`what` names it in the messages).

    >>> NumberIn(0.1, 100, "number of frames a second")("25")
    25.0
    """

    def __init__(self, low: float, high: float, what: str = "number") -> None:
        self.low, self.high, self.what = low, high, what

    def __call__(self, text: str) -> float:
        value = _parse_number(text, self.what)
        if self.low > 0 and not value > 0:
            raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
        if not self.low <= value <= self.high:
            raise argparse.ArgumentTypeError(
                f"expected a {self.what} from {self.low:g} to {self.high:g}, got {text!r}"
            )
        return value


class IntegerIn:
    """An argparse type: an integer in [low, high], refused by its digits before conversion."""

    def __init__(self, low: int, high: int, what: str = "integer") -> None:
        self.low, self.high, self.what = low, high, what

    def __call__(self, text: str) -> int:
        digits = text.strip().lstrip("+-")
        if not digits.isdigit() or not digits.isascii() or len(digits) > 20:
            raise argparse.ArgumentTypeError(f"expected an {self.what}, got {text!r}")
        value = int(text)
        if not self.low <= value <= self.high:
            raise argparse.ArgumentTypeError(
                f"expected an {self.what} from {self.low} to {self.high}, got {text!r}"
            )
        return value


# The options' ranges: what the tool can do (docs/language.md, "Limits").
SEED = IntegerIn(0, 2**64 - 1, "integer seed")
FPS = NumberIn(0.1, 100.0, "number of frames a second")
SCALE = NumberIn(0.01, 20.0, "scale")
SECONDS = NumberIn(1e-3, 1e6, "number of seconds")
COUNT = IntegerIn(1, 1_000_000, "integer count")


def output_path(text: str) -> str:
    """An argparse type: a file or folder name that is not empty."""
    if not text.strip():
        raise argparse.ArgumentTypeError("expected a file or folder name, got an empty one")
    return text


def _refine_seconds(text: str) -> float:
    return non_negative_number(text, "number of seconds")


def add_refine_option(p: argparse.ArgumentParser) -> None:
    """``--refine S`` of the commands that run a scenario (run, play, report)."""
    p.add_argument(
        "--refine",
        type=_refine_seconds,
        metavar="S",
        help="seconds each lattice plan is improved for, stopping early only at the lower "
        "bound (default: hybrid until it stops paying, at most twice its first plan's time; "
        "prioritized and lacam 0; paper ignores it)",
    )


def report_error(exc: RobomoveError) -> None:
    """Print a robomove error on standard error."""
    if isinstance(exc, DiagnosticError):
        for d in exc.diagnostics:
            print(d.render(), file=sys.stderr)
        n = len(exc.diagnostics)
        if n > 1:
            print(f"{n} errors", file=sys.stderr)
    else:
        print(f"error: {printable(str(exc))}", file=sys.stderr)


def guarded(fn: Callable[[], int]) -> int:
    """Run `fn`; turn a RobomoveError into a message and exit code 2."""
    try:
        return fn()
    except RobomoveError as exc:
        report_error(exc)
        return EXIT_BAD_INPUT
