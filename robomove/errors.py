"""The project's error types: every failure a user can cause is one of these.

The library raises them; only the command line turns them into messages and exit codes.
"""

from __future__ import annotations

import unicodedata
from dataclasses import dataclass

# A quoted source line shows at most this many characters around the caret.
_SHOWN = 120


def printable(text: str) -> str:
    r"""`text` with every control or format character (ESC, CR, BEL, bidi overrides, ...)
    written as a visible escape such as ``\x1b``, so that text from a file can never drive a
    terminal. Tabs and spaces are kept.

    >>> print(printable("a\x1b[2Jb c"))
    a\x1b[2Jb c
    >>> print(printable("café \u202e"))
    café \u202e
    """
    if text.isprintable():
        return text
    out = []
    for ch in text:
        if ch in "\t " or ch.isprintable() or unicodedata.category(ch)[0] not in "CZ":
            out.append(ch)
        else:
            out.append(ch.encode("unicode_escape").decode("ascii"))
    return "".join(out)


@dataclass(frozen=True)
class Diagnostic:
    """One problem at one place in a text file (1-based line and column)."""

    message: str
    file: str
    line: int
    column: int
    source_line: str = ""
    width: int = 1
    hint: str | None = None

    def render(self) -> str:
        r"""Format as ``file:line:col: error: message``, the line, a caret and the hint.

        Control characters of the file are shown as escapes (the caret moves with them), and
        a long line is cut to the part around the caret.

        >>> print(Diagnostic("bad", "f.rmv", 1, 8, 'title "\x1b]0;x"', 3).render())
        f.rmv:1:8: error: bad
          title "\x1b]0;x"
                 ^^^^^^
        """
        out = [
            f"{printable(self.file)}:{self.line}:{self.column}: error: {printable(self.message)}"
        ]
        if self.source_line:
            text = self.source_line.rstrip("\n")
            col0 = max(0, self.column - 1)
            start = max(0, col0 - _SHOWN // 2) if len(text) > _SHOWN else 0
            before = printable(text[start:col0].expandtabs(1))
            part = printable(text[col0 : col0 + max(1, self.width)].expandtabs(1))
            after = printable(text[col0 + max(1, self.width) :].expandtabs(1))
            lead = "..." if start > 0 else ""
            shown = lead + before + part + after
            if len(shown) > _SHOWN + len(lead):
                shown = shown[: _SHOWN + len(lead)] + "..."
            out.append(f"  {shown}")
            width = max(1, min(len(part), _SHOWN))
            out.append("  " + " " * (len(lead) + len(before)) + "^" * width)
        if self.hint:
            out.append(f"  hint: {printable(self.hint)}")
        return "\n".join(out)


class RobomoveError(Exception):
    """Base of every error robomove raises on purpose."""


class DiagnosticError(RobomoveError):
    """An error that carries one or more positioned diagnostics."""

    def __init__(self, diagnostics: list[Diagnostic]) -> None:
        self.diagnostics = list(diagnostics)
        super().__init__("\n".join(d.render() for d in self.diagnostics))


class ScenarioSyntaxError(DiagnosticError):
    """The text is not in the .rmv language (the first syntax error only)."""


class ScenarioError(DiagnosticError):
    """The text parses but breaks the rules of a scenario (every such error of the file)."""


class InputFormatError(DiagnosticError):
    """A data file (trajectory JSON, MovingAI map or scenario) is malformed."""


class PlanningError(RobomoveError):
    """A planner cannot work on this problem (for example a start that cannot reach the lattice)."""
