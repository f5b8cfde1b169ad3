"""`robomove COMMAND --help` and `--version` answer at once: they import no heavy module."""

from __future__ import annotations

import subprocess
import sys

from robomove.cli import COMMANDS

HEAVY = ("lark", "numpy", "rich", "PIL", "robomove.mapf", "robomove.planners", "robomove.dsl")

_PROBE = """
import contextlib, io, sys
from robomove.cli import main
for argv in {argvs!r}:
    with contextlib.redirect_stdout(io.StringIO()) as out:
        try:
            main(argv)
            code = None
        except SystemExit as exc:
            code = exc.code
    print(code, (out.getvalue().splitlines() or [''])[0])
print(sorted(m for m in sys.modules if m.split('.')[0] in {heavy!r} or m.startswith({heavy!r})))
"""


def _probe(argvs: list[list[str]]) -> tuple[list[str], str]:
    """(per argv, its exit code and first line of output; the heavy modules imported after all
    of them) of ``main(argv)`` for each argv in turn, in one fresh interpreter."""
    done = subprocess.run(
        [sys.executable, "-c", _PROBE.format(argvs=argvs, heavy=HEAVY)],
        capture_output=True,
        text=True,
        input="",
        check=True,
        timeout=60,
    )
    lines = done.stdout.strip().splitlines()
    return lines[:-1], lines[-1]


def test_every_command_help_and_version_import_no_parser_planner_numpy_or_rich() -> None:
    commands = [name for name, _module, _help in COMMANDS]
    argvs = [[c, option] for c in commands for option in ("--help", "--version")]
    answers, modules = _probe(argvs)
    assert modules == "[]"
    for (command, option), answer in zip(argvs, answers, strict=True):
        expected = "0 robomove " if option == "--version" else f"0 usage: robomove {command}"
        assert answer.startswith(expected), (command, option, answer)


def test_checking_a_file_imports_the_parser() -> None:
    """The probe sees imports: a real check loads lark (so the empty list above is no artefact
    of the probe)."""
    _answers, modules = _probe([["check", "-"]])
    assert "lark" in modules


def test_report_formats_named_in_the_cli_are_the_renderers() -> None:
    from robomove.cli.view import REPORT_FORMATS
    from robomove.render.gif import FORMATS

    assert REPORT_FORMATS == FORMATS
