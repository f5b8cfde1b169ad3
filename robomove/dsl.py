"""Parse `.rmv` text into a :class:`~robomove.model.Scenario`.

The grammar (``grammar/robomove.lark``) is loaded once and run with lark's LALR parser; a thin
transformer, applied while parsing, turns each line into a :class:`Statement` that carries a
model object and the source positions of its parts. :func:`build` assembles the statements
into a Scenario and reports the problems that only the whole file shows (a second
``workspace``, a setting given twice); :mod:`robomove.validate` does every other check of the
language reference.

Syntax errors become :class:`~robomove.errors.ScenarioSyntaxError` with a message in the
language's own words (the nearest keyword for a misspelt one, a missing parenthesis, a
missing ``->``); lark's token names never reach the user.
"""

from __future__ import annotations

import contextlib
import difflib
import functools
import gc
import re
import unicodedata
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

import lark
from lark.exceptions import UnexpectedCharacters, UnexpectedInput, UnexpectedToken, VisitError

from robomove import fileio, limits, resources, validate
from robomove.errors import Diagnostic, RobomoveError, ScenarioError, ScenarioSyntaxError
from robomove.model import (
    Action,
    AddBlock,
    AddRobot,
    AddWall,
    Block,
    Event,
    Point,
    RemoveObstacle,
    RemoveRobot,
    Robot,
    Scenario,
    Span,
    Wall,
)
from robomove.validate import Located

# Statement keywords, in the order the reference lists them; the ones a line may start with.
STATEMENT_KEYWORDS: tuple[str, ...] = (
    "title",
    "workspace",
    "robot_size",
    "speed",
    "grid",
    "planner",
    "motion",
    "wall",
    "block",
    "robot",
    "at",
)
# Keyword terminals of the grammar and the word each stands for.
_KEYWORD_TERMINALS: dict[str, str] = {
    "TITLE": "title",
    "WORKSPACE": "workspace",
    "ROBOT_SIZE": "robot_size",
    "SPEED": "speed",
    "GRID": "grid",
    "PLANNER": "planner",
    "MOTION": "motion",
    "WALL": "wall",
    "BLOCK": "block",
    "ROBOT": "robot",
    "PRIORITY": "priority",
    "AT": "at",
    "ADD": "add",
    "REMOVE": "remove",
    "SECONDS": "s",
}
# How the other terminals are named in messages.
_TERMINAL_WORDS: dict[str, str] = {
    "POINT": "a point such as (20,40)",
    "SIZE": "a size such as 640 x 480",
    "NUMBER": "a number",
    "INT": "an integer",
    "NAT": "a name",
    "IDENT": "a name",
    "STRING": 'a "quoted" string',
    "ARROW_POINT": "'->' and a point",
    "_NL": "the end of the line",
    "$END": "the end of the file",
}

_NUMBER = r"-?[0-9]+(?:\.[0-9]+)?"
# Coordinates, sizes, speeds and times are limited to this magnitude (a billion pixels or
# seconds), so that the geometry never meets overflowing or infinite values; priorities too.
MAX_NUMBER = limits.MAX_NUMBER
_POINT_RE = re.compile(rf"\(\s*({_NUMBER})\s*,\s*({_NUMBER})\s*\)")
_SIZE_RE = re.compile(rf"({_NUMBER})\s*x\s*({_NUMBER})")
# Words as a user sees them (any letters, so that a misspelling with an accent is one word).
_WORD_RE = re.compile(r"[^\W\d][\w-]*")
_UNESCAPE_RE = re.compile(r"\\([\"\\])")

Parts = dict[str, Located]


@dataclass(frozen=True)
class Setting:
    """A one-value statement: ``title``, ``workspace``, ``robot_size``, ``speed``, ``grid``,
    ``planner``. `value` is a str, a float, a (W, H) size or a tuple of points."""

    keyword: str
    value: Any
    rect: bool = False  # `workspace W x H` rather than a list of points


@dataclass(frozen=True)
class Statement:
    """One parsed line: its model object (a Setting, Wall, Block, Robot or Event), the span of
    the whole statement and the positions of its named parts (``name``, ``start``, ``p0``,
    ``size``, ``time``, ...), and problems only visible in the line itself."""

    item: Setting | Wall | Block | Robot | Event
    span: Span
    parts: Parts
    problems: tuple[tuple[str, Located, str | None], ...] = ()


@dataclass(frozen=True)
class ParsedFile:
    """The statements of a file in file order, with the file's name and lines."""

    file: str
    lines: tuple[str, ...]
    statements: tuple[Statement, ...] = field(default=())

    def source(self) -> validate.Source:
        """The positions :func:`robomove.validate.check` needs for its diagnostics."""
        settings: dict[str, Located] = {}
        for st in self.statements:
            if isinstance(st.item, Setting):
                settings.setdefault(st.item.keyword, st.parts["value"])
        return validate.Source(
            file=self.file,
            lines=self.lines,
            parts={st.span.line: st.parts for st in self.statements},
            settings=settings,
        )


# --------------------------------------------------------------------------- values of tokens


def _span(first: Located, last: Located) -> Span:
    return Span(first.line, first.column, last.end_line, last.end_column)


class _TooLarge(Exception):
    """Raised inside the transformer for a number or string beyond its limit."""

    def __init__(self, where: Any, message: str = "", hint: str = "") -> None:
        super().__init__(str(where)[:40])
        self.where = where
        self.message = message or "this number is too large"
        self.hint = hint or f"numbers must lie between -{MAX_NUMBER:.0f} and {MAX_NUMBER:.0f}"


def _float(text: str, tok: Any) -> float:
    if len(text) > limits.MAX_DIGITS and len(text.lstrip("-0").split(".")[0]) > 10:
        raise _TooLarge(tok)  # refused before converting thousands of digits
    value = float(text)
    if not -MAX_NUMBER <= value <= MAX_NUMBER:
        raise _TooLarge(tok)
    return value


def _priority(tok: Any) -> int:
    """The value of a priority: an integer within ±MAX_PRIORITY (checked on the digits, so a
    5,000-digit number is refused without converting it)."""
    digits = str(tok).lstrip("-").lstrip("0")
    if len(digits) > len(str(limits.MAX_PRIORITY)) or abs(int(tok)) > limits.MAX_PRIORITY:
        raise _TooLarge(
            tok,
            "this priority is too large",
            f"priorities are integers between -{limits.MAX_PRIORITY} and {limits.MAX_PRIORITY}",
        )
    return int(tok)


def _point(tok: Any) -> Point:
    """The value of a POINT or ARROW_POINT token."""
    m = _POINT_RE.search(tok)
    assert m is not None  # the terminal's own pattern
    return (_float(m.group(1), tok), _float(m.group(2), tok))


class _PointPart:
    """Where the point of an ARROW_POINT token ``-> (x,y)`` stands (after the arrow)."""

    __slots__ = ("_tok",)

    def __init__(self, tok: Any) -> None:
        self._tok = tok

    @property
    def line(self) -> int:
        return int(self._tok.line)

    @property
    def column(self) -> int:
        return int(self._tok.column) + str(self._tok).index("(")

    @property
    def end_line(self) -> int:
        return int(self._tok.end_line)

    @property
    def end_column(self) -> int:
        return int(self._tok.end_column)


def _size(tok: Any) -> tuple[float, float]:
    m = _SIZE_RE.fullmatch(tok)
    assert m is not None
    return (_float(m.group(1), tok), _float(m.group(2), tok))


def _name(tok: Any) -> str:
    return str(tok)


def _string(tok: Any) -> str:
    """The text of a STRING token (at most max_string_chars long)."""
    limit = limits.max_string_chars()
    if len(tok) - 2 > limit:
        raise _TooLarge(
            tok,
            f"this string is longer than {limit:,} characters",
            "a title is a short name; set ROBOMOVE_MAX_STRING_CHARS to allow longer ones",
        )
    return _UNESCAPE_RE.sub(r"\1", str(tok)[1:-1])


class _Builder(lark.Transformer[Any, Any]):
    """Rule -> Statement, one method per rule; run inline by the LALR parser (stateless)."""

    def start(self, children: list[Statement]) -> list[Statement]:
        return children

    def _setting(self, c: list[Any], value: Any, *, rect: bool = False) -> Statement:
        return Statement(
            Setting(str(c[0]), value, rect), _span(c[0], c[-1]), {"keyword": c[0], "value": c[1]}
        )

    def title(self, c: list[Any]) -> Statement:
        return self._setting(c, _string(c[1]))

    def workspace_rect(self, c: list[Any]) -> Statement:
        return self._setting(c, _size(c[1]), rect=True)

    def workspace_poly(self, c: list[Any]) -> Statement:
        st = self._setting(c, tuple(_point(t) for t in c[1:]))
        parts: Parts = {"keyword": c[0], "value": _span(c[1], c[-1])}
        parts.update({f"p{i}": t for i, t in enumerate(c[1:])})
        return Statement(st.item, st.span, parts)

    def robot_size(self, c: list[Any]) -> Statement:
        return self._setting(c, _float(c[1], c[1]))

    speed = robot_size
    grid = robot_size

    def planner(self, c: list[Any]) -> Statement:
        return self._setting(c, str(c[1]))

    motion = planner

    def wall(self, c: list[Any]) -> Statement:
        parts: Parts = {"keyword": c[0]}
        rest = c[1:]
        name = None
        if rest[0].type != "POINT":
            name = _name(rest[0])
            parts["name"] = rest[0]
            rest = rest[1:]
        parts["p0"] = rest[0]
        for i, t in enumerate(rest[1:], start=1):
            parts[f"p{i}"] = _PointPart(t)
        span = _span(c[0], c[-1])
        return Statement(Wall(name, tuple(_point(t) for t in rest), span), span, parts)

    def block(self, c: list[Any]) -> Statement:
        parts: Parts = {"keyword": c[0], "corner": c[-2], "size": c[-1]}
        name = None
        if len(c) == 4:
            name = _name(c[1])
            parts["name"] = c[1]
        span = _span(c[0], c[-1])
        return Statement(Block(name, _point(c[-2]), _size(c[-1]), span), span, parts)

    def robot(self, c: list[Any]) -> Statement:
        parts: Parts = {"keyword": c[0], "name": c[1], "start": c[2], "goal": _PointPart(c[3])}
        problems: list[tuple[str, Located, str | None]] = []
        priority = 0
        speed: float | None = None
        for key, value in zip(c[4::2], c[5::2], strict=True):
            word = str(key)
            if word in parts:
                problems.append((f"'{word}' is given twice for this robot", key, None))
            parts[word] = value
            parts[word + "_keyword"] = key
            if key.type == "PRIORITY":
                priority = _priority(value)
            else:
                speed = _float(value, value)
        span = _span(c[0], c[-1])
        robot = Robot(_name(c[1]), _point(c[2]), _point(c[3]), priority, speed, span)
        return Statement(robot, span, parts, tuple(problems))

    def event(self, c: list[Any]) -> Statement:
        at, time = c[0], c[1]
        rest = c[3:] if c[2].type == "SECONDS" else c[2:]
        parts: Parts = {"keyword": at, "time": time}
        action: Action
        problems: tuple[tuple[str, Located, str | None], ...] = ()
        last: Located
        if rest[0].type == "ADD":
            inner: Statement = rest[1]
            parts.update(inner.parts)
            parts["keyword"] = at
            parts["action"] = rest[0]
            problems = inner.problems
            last = inner.span
            item = inner.item
            if isinstance(item, Robot):
                action = AddRobot(item)
            elif isinstance(item, Wall):
                action = AddWall(item)
            else:
                assert isinstance(item, Block)
                action = AddBlock(item)
        else:
            kind, name_tok = rest[1], rest[2]
            parts["action"] = rest[0]
            parts["kind"] = kind
            parts["name"] = name_tok
            last = name_tok
            name = _name(name_tok)
            if kind.type == "ROBOT":
                action = RemoveRobot(name)
            else:
                action = RemoveObstacle(name, "wall" if kind.type == "WALL" else "block")
        span = _span(at, last)
        return Statement(Event(_float(time, time), action, span), span, parts, problems)


@contextlib.contextmanager
def _gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector. Parsing and checking allocate many small objects
    and no reference cycles, and on a big file the collector's passes over them cost a fifth
    of the time."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


@functools.cache
def _parser() -> lark.Lark:
    """The grammar, loaded once per process.

    The transformer runs inside the LALR parser (no tree is built) and takes every position
    from the tokens themselves, which is what lark's ``propagate_positions`` would compute for
    each rule; leaving that option off makes a 10,000-statement file parse a fifth faster.
    """
    return lark.Lark(
        resources.grammar_path().read_text(encoding="utf-8"),
        parser="lalr",
        lexer="contextual",
        propagate_positions=False,
        maybe_placeholders=False,
        transformer=_Builder(),
    )


# --------------------------------------------------------------------------------- entry points


def parse_statements(text: str, *, file: str = "<scenario>") -> ParsedFile:
    """Parse `text` into statements, in file order, without the semantic checks.

    Raises ScenarioSyntaxError for the first syntax error.
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    # Lines as the grammar counts them: only "\n" ends a line (str.splitlines would also split
    # at form feeds and other separators, which are spaces or string characters here).
    lines = tuple(line.removesuffix("\r") for line in text.split("\n"))
    if text.endswith("\n"):
        lines = lines[:-1]
    if "\0" in text:
        raise ScenarioSyntaxError(
            [Diagnostic("this looks like a binary file, not a .rmv text", file, 1, 1)]
        )
    _check_sizes(text, lines, file)
    _check_limits_early(text, lines, file)
    source = text if text.endswith("\n") else text + "\n"
    try:
        with _gc_paused():
            statements = cast(list[Statement], _parser().parse(source))
    except VisitError as exc:  # lark wraps what a transformer raises; show the real error
        if isinstance(exc.orig_exc, RobomoveError):
            raise exc.orig_exc from None
        raise
    except _TooLarge as exc:
        raise ScenarioSyntaxError(
            [validate.diagnostic(exc.message, exc.where, file, lines, exc.hint)]
        ) from None
    except UnexpectedInput as exc:
        raise _syntax_error(exc, file, lines) from None
    return ParsedFile(file, lines, tuple(statements))


def _check_sizes(text: str, lines: tuple[str, ...], file: str) -> None:
    """Refuse a file or a line beyond the input limits before the lexer sees it (the lexer
    spends about 200 bytes per character of a line)."""
    limit = limits.max_input_bytes()
    if len(text) > limit:
        raise ScenarioSyntaxError(
            [
                Diagnostic(
                    f"the file is longer than the input limit of {limit:,} characters",
                    file,
                    1,
                    1,
                    hint="set ROBOMOVE_MAX_INPUT_BYTES to raise it",
                )
            ]
        )
    longest = limits.max_line_chars()
    if len(text) <= longest:
        return
    for number, line in enumerate(lines, start=1):
        if len(line) > longest:
            raise ScenarioSyntaxError(
                [
                    Diagnostic(
                        f"this line has {len(line):,} characters, more than the limit of "
                        f"{longest:,}",
                        file,
                        number,
                        longest + 1,
                        source_line=line,
                        hint="split it into several statements; set ROBOMOVE_MAX_LINE_CHARS "
                        "to allow longer lines",
                    )
                ]
            )


# Lines the early limit check reads: the settings that size the lattice, and robots.
_SIZING_RE = re.compile(r"[ \t]*(?:workspace|grid|robot_size|planner)(?![A-Za-z0-9_-])")
_ROBOT_RE = re.compile(
    r"^[ \t]*(?:robot|at[ \t]+[0-9.]+[ \t]*s?[ \t]+add[ \t]+robot)(?![A-Za-z0-9_-])", re.M
)
# Files shorter than this parse within a second anyway.
_EARLY_CHECK_CHARS = 200_000


def _check_limits_early(text: str, lines: tuple[str, ...], file: str) -> None:
    """On a big file, refuse a lattice or distance tables beyond the limits before parsing
    every statement: only the sizing settings are parsed (the other lines blanked, so the
    positions hold) and the robots are counted. A file whose settings do not parse on their
    own is left to the full parse, which reports the syntax error."""
    if len(text) < _EARLY_CHECK_CHARS:
        return
    sizing_lines = [i for i, line in enumerate(lines) if _SIZING_RE.match(line)]
    if not sizing_lines:
        return
    # up to the last sizing line (usually near the top), the other lines blank
    kept = "\n".join(
        line if _SIZING_RE.match(line) else "" for line in lines[: sizing_lines[-1] + 1]
    )
    try:
        with _gc_paused():
            statements = cast(list[Statement], _parser().parse(kept + "\n"))
            sizing = ParsedFile(file, lines, tuple(statements))
    except (UnexpectedInput, VisitError, _TooLarge):
        return
    scenario, problems = build(sizing)
    if problems or not scenario.workspace:
        return
    robots = len(_ROBOT_RE.findall(text))
    diags = validate.lattice_problems(scenario, sizing.source(), robots=robots)
    if diags:
        raise ScenarioError(diags)


def build(parsed: ParsedFile) -> tuple[Scenario, list[Diagnostic]]:
    """Assemble statements into a Scenario; also return the problems only the whole file
    shows: no or a second ``workspace``, a setting given twice, a repeated robot option."""
    diags: list[Diagnostic] = []
    lines = parsed.lines

    def report(message: str, where: Located, hint: str | None = None) -> None:
        diags.append(validate.diagnostic(message, where, parsed.file, lines, hint))

    settings: dict[str, Any] = {}
    first_line: dict[str, int] = {}
    walls: list[Wall] = []
    blocks: list[Block] = []
    robots: list[Robot] = []
    events: list[Event] = []
    for st in parsed.statements:
        for message, where, hint in st.problems:
            report(message, where, hint)
        item = st.item
        if isinstance(item, Robot):
            robots.append(item)
        elif isinstance(item, Wall):
            walls.append(item)
        elif isinstance(item, Block):
            blocks.append(item)
        elif isinstance(item, Event):
            events.append(item)
        else:
            key = item.keyword
            if key in settings:
                what = "a second 'workspace'" if key == "workspace" else f"'{key}' is given twice"
                report(
                    what,
                    st.parts["keyword"],
                    f"the first one is on line {first_line[key]}; keep only one",
                )
                continue
            settings[key] = item
            first_line[key] = st.span.line
    if not parsed.statements:
        report(
            "the scenario is empty",
            Span(1, 1, 1, 1),
            "a scenario needs at least a workspace, for example: workspace 640 x 480",
        )
    elif "workspace" not in settings:
        report(
            "the scenario has no 'workspace' statement",
            parsed.statements[0].span,
            "add one, for example: workspace 640 x 480",
        )
    ws: Setting | None = settings.get("workspace")
    workspace: tuple[Point, ...] = ()
    workspace_size: tuple[float, float] | None = None
    if ws is not None:
        if ws.rect:
            w, h = ws.value
            workspace_size = (w, h)
            workspace = ((0.0, 0.0), (w, 0.0), (w, h), (0.0, h))
        else:
            workspace = ws.value

    def value(key: str) -> Any:
        s: Setting | None = settings.get(key)
        return None if s is None else s.value

    scenario = Scenario(
        workspace=workspace,
        walls=tuple(walls),
        blocks=tuple(blocks),
        robots=tuple(robots),
        events=tuple(sorted(events, key=lambda e: e.time)),
        title=value("title"),
        workspace_size=workspace_size,
        robot_size_setting=value("robot_size"),
        speed_setting=value("speed"),
        grid_setting=value("grid"),
        planner_setting=value("planner"),
        motion_setting=value("motion"),
        source=parsed.file,
    )
    return scenario, diags


def parse(text: str, *, file: str = "<scenario>", check: bool = True) -> Scenario:
    """Parse `.rmv` text into a Scenario.

    Raises ScenarioSyntaxError for the first syntax error, then (with `check`, the default)
    ScenarioError listing every semantic problem of the file, in line order.
    """
    parsed = parse_statements(text, file=file)
    with _gc_paused():
        scenario, diags = build(parsed)
        if check:
            diags.extend(validate.check(scenario, parsed.source()))
    if diags:
        diags.sort(key=lambda d: (d.line, d.column))
        raise ScenarioError(diags)
    return scenario


def load(path: str | Path, *, check: bool = True) -> Scenario:
    """Read and parse a `.rmv` file (UTF-8). Raises RobomoveError if it cannot be read."""
    return parse(fileio.read_text(path), file=str(path), check=check)


# ------------------------------------------------------------------------------ syntax errors


def _describe(terminals: Iterator[str] | set[str] | frozenset[str]) -> list[str]:
    """Human words for a set of terminal names, keywords first, sorted, no duplicates."""
    words: set[str] = set()
    for t in terminals:
        if t in _KEYWORD_TERMINALS:
            words.add(f"'{_KEYWORD_TERMINALS[t]}'")
        elif t in _TERMINAL_WORDS:
            words.add(_TERMINAL_WORDS[t])
    return sorted(words, key=lambda w: (not w.startswith("'"), w))


def _join(words: list[str]) -> str:
    if not words:
        return "something else"
    if len(words) == 1:
        return words[0]
    return ", ".join(words[:-1]) + " or " + words[-1]


def _word_at(line: str, col0: int) -> tuple[int, str]:
    """The name-like word that contains 0-based column `col0`, as (start column, word)."""
    for m in _WORD_RE.finditer(line):
        if m.start() <= col0 < m.end():
            return m.start(), m.group()
    return col0, ""


def _point_problem(rest: str) -> tuple[str, int, str] | None:
    """Why the text `rest` (which starts where a point was expected) is not a point:
    (message, offset of the caret in `rest`, hint), or None if it does not look like one."""
    num = _NUMBER
    hint = "a point is written (x,y), for example (20,40)"
    if rest.startswith("("):
        if re.match(rf"\(\s*{num}\s*,\s*{num}\s*(?!\s*[0-9.)])", rest):
            m = re.match(rf"\(\s*{num}\s*,\s*{num}", rest)
            assert m is not None
            return ("missing ')' to close the point", m.end(), hint)
        m = re.match(rf"\(\s*{num}\s+(?={num})", rest)
        if m:
            return ("missing ',' between the two coordinates", m.end(), hint)
        m = re.match(r"\(\s*", rest)
        assert m is not None
        return ("this point is not (x,y) with two numbers", m.end(), hint)
    if re.match(rf"{num}\s*,\s*{num}\s*\)", rest):
        return ("missing '(' to open the point", 0, hint)
    return None


def _syntax_error(exc: UnexpectedInput, file: str, lines: tuple[str, ...]) -> ScenarioSyntaxError:
    """Turn lark's exception into one friendly Diagnostic."""
    line_no = max(1, exc.line) if isinstance(exc.line, int) and exc.line > 0 else len(lines) or 1
    col = max(1, exc.column) if isinstance(exc.column, int) and exc.column > 0 else 1
    text = lines[line_no - 1] if line_no <= len(lines) else ""
    expected: set[str] = set()
    found_type = ""
    found = ""
    if isinstance(exc, UnexpectedToken):
        expected = set(exc.expected)
        found_type = exc.token.type
        found = str(exc.token)
        if found_type in ("_NL", "$END"):
            col = len(text) + 1
            found = ""
    elif isinstance(exc, UnexpectedCharacters):
        expected = set(exc.allowed or ())
        found = text[col - 1 : col] if col - 1 < len(text) else ""
    col0 = col - 1
    start_col, word = _word_at(text, col0)
    hint: str | None
    found_width = len(found)
    if not found.isprintable():
        found = found.encode("unicode_escape").decode("ascii")

    def diag(message: str, column0: int, width: int, hint: str | None) -> ScenarioSyntaxError:
        where = Span(line_no, column0 + 1, line_no, column0 + 1 + max(1, width))
        return ScenarioSyntaxError([validate.diagnostic(message, where, file, lines, hint)])

    # 1. The line does not start with a statement keyword.
    first = _WORD_RE.match(text.lstrip())
    lead = len(text) - len(text.lstrip())
    starts_statement = bool(expected & {"TITLE", "WORKSPACE", "ROBOT", "AT"})
    if starts_statement and col0 <= lead:
        if first is None:
            return diag(
                f"a statement cannot start with '{found or text[col0 : col0 + 1]}'",
                col0,
                1,
                "a line starts with one of: " + ", ".join(STATEMENT_KEYWORDS),
            )
        bad = first.group()
        close = difflib.get_close_matches(bad.lower(), (*STATEMENT_KEYWORDS, "add"), n=1)
        if bad.lower() in STATEMENT_KEYWORDS:
            hint = "keywords are lowercase: " + bad.lower()
        elif close and close[0] == "add":
            hint = "an event starts with its time: at 6 add robot ..."
        elif close:
            hint = f"did you mean '{close[0]}'?"
        else:
            hint = "a line starts with one of: " + ", ".join(STATEMENT_KEYWORDS)
        return diag(f"unknown statement '{bad}'", lead, len(bad), hint)

    # 2. A misspelt keyword inside the line.
    keywords = [_KEYWORD_TERMINALS[t] for t in expected if t in _KEYWORD_TERMINALS]
    numeric = found_type in ("NUMBER", "INT", "NAT")
    if word and keywords and not numeric and found_type not in ("POINT", "SIZE", "STRING"):
        close = difflib.get_close_matches(word.lower(), keywords, n=1, cutoff=0.5)
        hint = (
            f"did you mean '{close[0]}'?"
            if close
            else f"expected {_join(_describe(expected))} here"
        )
        return diag(f"unknown word '{word}'", start_col, len(word), hint)

    # 3. A missing parenthesis or comma in a point.
    rest = text[col0:]
    if "ARROW_POINT" in expected and rest.startswith("->"):
        after = len(rest) - len(rest[2:].lstrip()) if rest[2:].strip() else -1
        if after < 0:
            return diag("the line ends too early: expected a point after '->'", col0, 2, None)
        col0, rest = col0 + after, rest[after:]
        expected.add("POINT")
    if "POINT" in expected:
        problem = _point_problem(rest)
        if problem is not None:
            message, offset, hint = problem
            return diag(message, col0 + offset, 1, hint)

    # 4. A missing arrow between two points.
    if "ARROW_POINT" in expected and found_type == "POINT":
        return diag(
            "missing '->' between the two points",
            col0,
            len(found),
            "write the start, an arrow and the goal: (20,20) -> (300,40)",
        )

    # 5. A number where a name or an integer belongs.
    if numeric and "NAT" in expected:
        return diag(
            f"'{found}' is not a name",
            col0,
            len(found),
            "a name is an identifier such as r1 or a non-negative integer such as 0",
        )
    if numeric and expected == {"INT"}:
        return diag(
            f"priority must be an integer, not {found}", col0, len(found), "for example: priority 2"
        )

    # 6. Strings: a control character inside, unquoted or not closed.
    if "STRING" in expected:
        if text[col0 : col0 + 1] == '"':
            inside = text[col0 + 1 :]
            closing = inside.find('"')
            ctl = next(
                (
                    i
                    for i, ch in enumerate(inside)
                    if ch != "\t" and unicodedata.category(ch) == "Cc"
                ),
                -1,
            )
            if ctl >= 0 and (closing < 0 or ctl < closing):
                return diag(
                    f"a string cannot hold the control character {inside[ctl]!r}",
                    col0 + 1 + ctl,
                    1,
                    "remove it; a string is plain text on one line",
                )
        if found.startswith('"'):
            return diag(
                "this string is not closed",
                col0,
                len(text) - col0,
                'a string is written in double quotes on one line: "text"',
            )
        return diag(
            f"unexpected '{word or found}': expected a \"quoted\" string",
            col0,
            len(word or found) or 1,
            f'write the title in double quotes: title "{text[col0:].strip()}"',
        )

    # 7. A line that ends too early, or anything else.
    want = _join(_describe(expected))
    if found_type in ("_NL", "$END"):
        return diag(f"the line ends too early: expected {want}", col0, 1, None)
    shown = found if found else text[col0 : col0 + 1]
    if found_type == "" and word:
        shown = word
    width = found_width or 1
    hint = None
    if "SIZE" in expected and numeric:
        hint = "a size is written W x H, for example 640 x 480"
    elif found == "\\r":
        hint = "lines end with a line feed (\\n) or \\r\\n, not a lone carriage return"
    elif found and not found.isascii():
        hint = "names and keywords use the ASCII letters, digits, '_' and '-'"
    if shown:
        return diag(f"unexpected '{shown}': expected {want}", col0, width, hint)
    return diag(f"expected {want}", col0, width, hint)
