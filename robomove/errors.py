"""The project's error types: every failure a user can cause is one of these.

The library raises them; only the command line turns them into messages and exit codes.
"""

from __future__ import annotations

from dataclasses import dataclass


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
        """Format as ``file:line:col: error: message``, the line, a caret and the hint."""
        out = [f"{self.file}:{self.line}:{self.column}: error: {self.message}"]
        if self.source_line:
            text = self.source_line.rstrip("\n").expandtabs(1)
            out.append(f"  {text}")
            out.append("  " + " " * max(0, self.column - 1) + "^" * max(1, self.width))
        if self.hint:
            out.append(f"  hint: {self.hint}")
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
