"""The .rmv parser: every statement, the lexical rules, and the syntax errors."""

from __future__ import annotations

import re
from pathlib import Path

import lark
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.lark import from_lark
from strategies import scenarios

from robomove import dsl, fmt, resources
from robomove.errors import DiagnosticError, RobomoveError, ScenarioError, ScenarioSyntaxError
from robomove.model import (
    AddBlock,
    AddRobot,
    AddWall,
    Block,
    RemoveObstacle,
    RemoveRobot,
    Robot,
    Wall,
)

WS = "workspace 640 x 480\n"


def syntax_error(text: str) -> tuple[int, int, str, str]:
    """(line, column, message, hint) of the syntax error that `text` raises."""
    with pytest.raises(ScenarioSyntaxError) as info:
        dsl.parse(text, file="t.rmv")
    (d,) = info.value.diagnostics
    assert d.file == "t.rmv"
    return d.line, d.column, d.message, d.hint or ""


# ------------------------------------------------------------------------------ statements


def test_title_and_settings() -> None:
    s = dsl.parse(
        'title "Paper, figures \\"1\\" to 9"\n' + WS + "robot_size 10\nspeed 12.5\ngrid 30\n"
        "planner lacam\n"
    )
    assert s.title == 'Paper, figures "1" to 9'
    assert s.robot_size_setting == 10.0 and s.robot_size == 10.0
    assert s.speed_setting == 12.5 and s.grid_setting == 30.0
    assert s.planner_setting == "lacam"


def test_defaults_are_none_in_the_model() -> None:
    s = dsl.parse(WS)
    assert (s.title, s.robot_size_setting, s.speed_setting) == (None, None, None)
    assert (s.grid_setting, s.planner_setting) == (None, None)
    assert (s.robot_size, s.speed, s.grid, s.planner) == (20.0, 20.0, 20.0, "hybrid")


def test_workspace_rectangle_sets_size_and_vertices() -> None:
    s = dsl.parse("workspace 640x480")
    assert s.workspace_size == (640.0, 480.0)
    assert s.workspace == ((0.0, 0.0), (640.0, 0.0), (640.0, 480.0), (0.0, 480.0))


def test_workspace_polygon() -> None:
    s = dsl.parse("workspace (0,0) (640,0) (640,240) ( 420 , 240 ) (420,480) (0,480)\n")
    assert s.workspace_size is None
    assert s.workspace[3] == (420.0, 240.0) and len(s.workspace) == 6


def test_walls_named_unnamed_and_polylines() -> None:
    s = dsl.parse(
        WS + "wall w1 (100,0) -> (100,200)\nwall (0,300) -> (250,300)\n"
        "wall w2 (300,100) -> (400,100)->(400,250)\n"
    )
    assert s.walls == (
        Wall("w1", ((100.0, 0.0), (100.0, 200.0))),
        Wall(None, ((0.0, 300.0), (250.0, 300.0))),
        Wall("w2", ((300.0, 100.0), (400.0, 100.0), (400.0, 250.0))),
    )
    assert s.walls[2].segments() == (
        ((300.0, 100.0), (400.0, 100.0)),
        ((400.0, 100.0), (400.0, 250.0)),
    )


def test_blocks() -> None:
    s = dsl.parse(WS + "block b1 (200,200) 80 x 40\nblock (0,0) 20x20\n")
    assert s.blocks == (
        Block("b1", (200.0, 200.0), (80.0, 40.0)),
        Block(None, (0.0, 0.0), (20.0, 20.0)),
    )
    assert s.blocks[0].bounds == (200.0, 200.0, 280.0, 240.0)


def test_robots_with_options_in_any_order() -> None:
    s = dsl.parse(
        WS + "robot 0 (20,20) -> (580,420)\nrobot 1 (20,60) -> (580,20) priority 2 speed 30\n"
        "robot r2 (60,60) -> (100,20) speed 7.5 priority -1\n"
    )
    assert s.robots == (
        Robot("0", (20.0, 20.0), (580.0, 420.0)),
        Robot("1", (20.0, 60.0), (580.0, 20.0), 2, 30.0),
        Robot("r2", (60.0, 60.0), (100.0, 20.0), -1, 7.5),
    )


def test_events_of_every_kind_and_time_forms() -> None:
    s = dsl.parse(
        WS + "wall w1 (300,0) -> (300,100)\nblock b1 (400,400) 20 x 20\nrobot 2 (0,0) -> (40,0)\n"
        "at 6 add robot 5 (20,440) -> (600,20) priority 1\n"
        "at 6.5s add wall w9 (500,0) -> (500,120)\n"
        "at 7 s add block b2 (200,200) 20 x 20\n"
        "at 10 remove robot 2\nat 12 s remove wall w1\nat 13 remove block b1\n"
    )
    times = [e.time for e in s.events]
    assert times == [6.0, 6.5, 7.0, 10.0, 12.0, 13.0]
    actions = [e.action for e in s.events]
    assert actions[0] == AddRobot(Robot("5", (20.0, 440.0), (600.0, 20.0), 1))
    assert actions[1] == AddWall(Wall("w9", ((500.0, 0.0), (500.0, 120.0))))
    assert actions[2] == AddBlock(Block("b2", (200.0, 200.0), (20.0, 20.0)))
    assert actions[3] == RemoveRobot("2")
    assert actions[4] == RemoveObstacle("w1", "wall")
    assert actions[5] == RemoveObstacle("b1", "block")
    assert [r.name for r in s.all_robots()] == ["2", "5"]
    assert s.entry_time("5") == 6.0


def test_events_sorted_by_time_stably() -> None:
    s = dsl.parse(
        WS + "robot a (0,0) -> (20,0)\nrobot b (0,40) -> (20,40)\n"
        "at 5 remove robot b\nat 1 add wall x1 (300,0) -> (300,20)\nat 5 remove robot a\n"
        "at 1 add wall x2 (320,0) -> (320,20)\n"
    )
    order = [
        (e.time, getattr(e.action, "name", None) or getattr(e.action, "wall", None).name)  # type: ignore[union-attr]
        for e in s.events
    ]
    assert order == [(1.0, "x1"), (1.0, "x2"), (5.0, "b"), (5.0, "a")]


def test_keywords_may_be_names() -> None:
    s = dsl.parse(
        WS + "robot robot (0,0) -> (20,0)\nrobot speed (0,40) -> (20,40) speed 3\n"
        "robot x (0,80) -> (20,80)\nwall wall (300,0) -> (300,20)\nblock at (400,0) 10 x 10\n"
        "at 1 remove block wall\n"
    )
    assert [r.name for r in s.robots] == ["robot", "speed", "x"]
    assert s.robots[1].speed == 3.0
    assert s.walls[0].name == "wall" and s.blocks[0].name == "at"


def test_integer_names_are_kept_as_written() -> None:
    s = dsl.parse(WS + "robot 007 (0,0) -> (20,0)\nrobot 7 (0,40) -> (20,40)\n")
    assert [r.name for r in s.robots] == ["007", "7"]


def test_lexical_freedom() -> None:
    text = (
        "\ufeff# a comment line\r\n\r\n  workspace\t640 x 480   # trailing\r\n"
        "robot 0 (  0 ,0 )->( 20, 0)\r\n\n\n# end"
    )
    s = dsl.parse(text)
    assert s.robots[0].goal == (20.0, 0.0) and s.workspace_size == (640.0, 480.0)


def test_negative_and_decimal_numbers() -> None:
    s = dsl.parse("workspace (-40,-20.5) (100,-20.5) (100,100) (-40,100)\n")
    assert s.workspace[0] == (-40.0, -20.5)


def test_spans_point_at_the_statements() -> None:
    s = dsl.parse(WS + "\n  robot 0 (0,0) -> (20,0)\nat 3 add robot 1 (40,0) -> (60,0)\n")
    span = s.robots[0].span
    assert span is not None and (span.line, span.column) == (3, 3)
    assert span.end_column == len("  robot 0 (0,0) -> (20,0)") + 1
    ev = s.events[0]
    assert ev.span is not None and (ev.span.line, ev.span.column) == (4, 1)


def test_check_false_skips_semantic_checks() -> None:
    s = dsl.parse(WS + "robot 0 (0,0) -> (900,900)\n", check=False)
    assert s.robots[0].goal == (900.0, 900.0)
    with pytest.raises(ScenarioError):
        dsl.parse(WS + "robot 0 (0,0) -> (900,900)\n")


def test_load_reads_a_file(tmp_path: Path) -> None:
    p = tmp_path / "a.rmv"
    p.write_text(WS + "robot 0 (0,0) -> (20,0)\n")
    s = dsl.load(p)
    assert s.source == str(p) and len(s.robots) == 1
    with pytest.raises(RobomoveError, match="cannot read"):
        dsl.load(tmp_path / "missing.rmv")
    (tmp_path / "bin.rmv").write_bytes(b"workspace\0\x01")
    with pytest.raises(RobomoveError, match="binary"):
        dsl.load(tmp_path / "bin.rmv")


def test_bundled_scenarios_parse_and_check() -> None:
    paths = resources.bundled_scenarios()
    assert len(paths) >= 5
    for path in paths:
        s = dsl.load(path)
        assert s.robots
    paper = dsl.load(resources.scenario_path())
    assert [r.name for r in paper.all_robots()] == ["0", "1", "2", "3", "4", "5"]
    horizontal = [w for w in paper.walls if w.points[0][1] == w.points[-1][1]]
    vertical = [w for w in paper.walls if w.points[0][0] == w.points[-1][0]]
    assert len(horizontal) == 5 and len(vertical) == 5
    assert isinstance(paper.events[0].action, AddRobot)


# ---------------------------------------------------------------------------- syntax errors

SYNTAX_ERRORS = [
    # text, line, column, message part, hint part
    ("robots 0 (0,0) -> (20,0)\n", 1, 1, "unknown statement 'robots'", "did you mean 'robot'?"),
    ("worksapce 640 x 480\n", 1, 1, "unknown statement 'worksapce'", "'workspace'"),
    (WS + "  blok (0,0) 20 x 20\n", 2, 3, "unknown statement 'blok'", "'block'"),
    (WS + "Robot 0 (0,0) -> (20,0)\n", 2, 1, "unknown statement 'Robot'", "lowercase"),
    (WS + "add robot 0 (0,0) -> (20,0)\n", 2, 1, "unknown statement 'add'", "at 6 add"),
    (WS + "robot 0 (0,0) -> (20,0) prority 2\n", 2, 25, "unknown word 'prority'", "'priority'"),
    (WS + "robot 0 (0,0) -> (20,0) speeed 2\n", 2, 25, "unknown word 'speeed'", "'speed'"),
    (WS + "at 5 add robots 5 (0,0) -> (20,0)\n", 2, 10, "unknown word 'robots'", "'robot'"),
    (WS + "at 5 remve robot 5\n", 2, 6, "unknown word 'remve'", "'remove'"),
    (WS + "robot 0 (0,0 -> (20,0)\n", 2, 13, "missing ')'", "(x,y)"),
    (WS + "robot 0 (0,0) -> (20,0\n", 2, 23, "missing ')'", "(x,y)"),
    (WS + "robot 0 0,0) -> (20,0)\n", 2, 9, "missing '('", "(x,y)"),
    (WS + "wall (0,0) -> 20,0)\n", 2, 15, "missing '('", "(x,y)"),
    (WS + "robot 0 (0 0) -> (20,0)\n", 2, 12, "missing ','", "(x,y)"),
    (WS + "robot 0 (0,0) (20,0)\n", 2, 15, "missing '->'", "(20,20) -> (300,40)"),
    (WS + "wall w (0,0) (20,0)\n", 2, 14, "missing '->'", "->"),
    (WS + "robot 0 (0,0) ->\n", 2, 15, "the line ends too early", ""),
    (WS + "robot 0 (0,0)\n", 2, 14, "the line ends too early", ""),
    ("workspace 640\n", 1, 11, "unexpected '640'", "W x H"),
    ("workspace\n", 1, 10, "the line ends too early", ""),
    (WS + "robot 1.5 (0,0) -> (20,0)\n", 2, 7, "'1.5' is not a name", "non-negative integer"),
    (WS + "robot -1 (0,0) -> (20,0)\n", 2, 7, "'-1' is not a name", "non-negative integer"),
    (WS + "robot 1 (0,0) -> (20,0) priority 1.5\n", 2, 34, "priority must be an integer", ""),
    (WS + "workspace 640 x 480 @\n", 2, 21, "unexpected '@'", ""),
    (WS + "@ robot\n", 2, 1, "cannot start with '@'", "title, workspace"),
    (WS + 'title "unterminated\n', 2, 7, "this string is not closed", "double quotes"),
    (WS + "title hello world\n", 2, 7, 'expected a "quoted" string', 'title "hello world"'),
    ("workspace 640 x 480\rrobot 0 (0,0) -> (20,0)\r", 1, 20, "unexpected '\\r'", "carriage"),
    (WS + "robót 0 (0,0) -> (20,0)\n", 2, 1, "unknown statement 'robót'", "'robot'"),
    (WS + "robot ró (0,0) -> (20,0)\n", 2, 8, "unexpected 'ró'", "ASCII"),
    (WS + "at 6 add (0,0)\n", 2, 10, "unexpected '(0,0)'", ""),
    ("\0\1\2", 1, 1, "binary", ""),
    (WS + "robot 0 (0,0) -> (20," + "9" * 400 + ")\n", 2, 15, "too large", "between"),
    (WS + "at 10000000000 remove robot 0\n", 2, 4, "too large", "between"),
    (WS + "speed -2000000000\n", 2, 7, "too large", "between"),
]


@pytest.mark.parametrize(("text", "line", "column", "message", "hint"), SYNTAX_ERRORS)
def test_syntax_errors(text: str, line: int, column: int, message: str, hint: str) -> None:
    got = syntax_error(text)
    assert got[:2] == (line, column), got
    assert message in got[2]
    assert hint in got[3]


LARK_WORDS = re.compile(
    r"\b(IDENT|NUMBER|INT|NAT|POINT|ARROW_POINT|SIZE|STRING|_NL|\$END|Token|__ANON)\b"
)


def shows_lark_names(message: str, hint: str | None) -> bool:
    """Whether lark's terminal names leak into a message (quoted user text aside)."""
    return bool(LARK_WORDS.search(re.sub(r"'[^']*'", "", message + " " + (hint or ""))))


@pytest.mark.parametrize(("text", "line", "column", "message", "hint"), SYNTAX_ERRORS)
def test_syntax_errors_never_show_lark_names(
    text: str, line: int, column: int, message: str, hint: str
) -> None:
    with pytest.raises(ScenarioSyntaxError) as info:
        dsl.parse(text)
    rendered = str(info.value)
    (d,) = info.value.diagnostics
    assert not LARK_WORDS.search(rendered), rendered
    assert not shows_lark_names(d.message, d.hint)
    assert "^" in rendered or "binary" in rendered


def test_syntax_error_renders_line_and_caret() -> None:
    with pytest.raises(ScenarioSyntaxError) as info:
        dsl.parse(WS + "robot 0 (0,0) -> (20,0) prority 2\n", file="x.rmv")
    assert str(info.value).splitlines() == [
        "x.rmv:2:25: error: unknown word 'prority'",
        "  robot 0 (0,0) -> (20,0) prority 2",
        "                          ^^^^^^^",
        "  hint: did you mean 'priority'?",
    ]


def test_only_the_first_syntax_error_is_reported() -> None:
    with pytest.raises(ScenarioSyntaxError) as info:
        dsl.parse(WS + "robots 0\nwals 2\n")
    assert len(info.value.diagnostics) == 1 and info.value.diagnostics[0].line == 2


# ------------------------------------------------------------------------------- hypothesis


def _grammar_for_generation() -> lark.Lark:
    return lark.Lark(resources.grammar_path().read_text(), parser="lalr")


def _pad(s: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return s.map(lambda v: f" {v} ")


KEYWORDS = {t: st.just(f" {w} ") for t, w in dsl._KEYWORD_TERMINALS.items()}
NUMBERS = st.one_of(
    st.integers(-50, 700).map(str),
    st.decimals(-50, 700, places=2, allow_nan=False, allow_infinity=False).map(str),
)
EXPLICIT = {
    **KEYWORDS,
    "NUMBER": _pad(NUMBERS),
    "INT": _pad(st.integers(-5, 10).map(str)),
    "NAT": _pad(st.integers(0, 10_000).map(str)),
    "IDENT": _pad(st.from_regex(r"[A-Za-z_][A-Za-z0-9_-]{0,6}", fullmatch=True)),
    "POINT": st.tuples(NUMBERS, NUMBERS).map(lambda p: f" ({p[0]},{p[1]}) "),
    "ARROW_POINT": st.tuples(NUMBERS, NUMBERS).map(lambda p: f" -> ({p[0]},{p[1]}) "),
    "SIZE": st.tuples(NUMBERS, NUMBERS).map(lambda p: f" {p[0]} x {p[1]} "),
    "COMMENT": st.just(" "),
}


def assert_parses_or_positioned_error(text: str) -> None:
    """The property every input must have: a Scenario, or our error with a position."""
    try:
        dsl.parse(text, file="f.rmv")
    except DiagnosticError as exc:
        assert isinstance(exc, ScenarioSyntaxError | ScenarioError)
        assert exc.diagnostics
        n_lines = max(1, len(text.split("\n")))
        for d in exc.diagnostics:
            assert d.file == "f.rmv"
            assert 1 <= d.line <= n_lines + 1, (d, text)
            assert d.column >= 1 and d.width >= 1
            assert not shows_lark_names(d.message, d.hint), d.render()


@pytest.mark.slow
@settings(max_examples=150)
@given(from_lark(_grammar_for_generation(), explicit=EXPLICIT))
def test_grammar_generated_text_parses_or_fails_cleanly(text: str) -> None:
    assert_parses_or_positioned_error(text)


@pytest.mark.slow
@settings(max_examples=60)
@given(from_lark(_grammar_for_generation(), explicit=EXPLICIT))
def test_grammar_generated_text_is_syntactically_valid(text: str) -> None:
    dsl.parse_statements(text)  # padded terminals: the grammar's strings lex and parse


MUTATION_CHARS = st.sampled_from([*'()->,x#"s 0123456789.-_\n\tabz@', "robot", "wall", "at"])


@st.composite
def mutated(draw: st.DrawFn) -> str:
    """A valid file (bundled or generated) with a few random edits."""
    if draw(st.booleans()):
        text = draw(st.sampled_from(resources.bundled_scenarios())).read_text()
    else:
        text = fmt.format_scenario(draw(scenarios(max_robots=4, max_events=3)))
    for _ in range(draw(st.integers(1, 4))):
        if not text:
            break
        i = draw(st.integers(0, len(text) - 1))
        op = draw(st.sampled_from(("delete", "insert", "replace", "truncate", "swap")))
        if op == "delete":
            j = draw(st.integers(i + 1, min(len(text), i + 6)))
            text = text[:i] + text[j:]
        elif op == "insert":
            text = text[:i] + draw(MUTATION_CHARS) + text[i:]
        elif op == "replace":
            text = text[:i] + draw(MUTATION_CHARS) + text[i + 1 :]
        elif op == "truncate":
            text = text[:i]
        else:
            lines = text.splitlines()
            a, b = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
            lines[a], lines[b] = lines[b], lines[a]
            text = "\n".join(lines)
    return text


@pytest.mark.slow
@settings(max_examples=200)
@given(mutated())
def test_mutated_files_parse_or_fail_cleanly(text: str) -> None:
    assert_parses_or_positioned_error(text)


@settings(max_examples=100)
@given(st.text(max_size=60))
def test_arbitrary_text_parses_or_fails_cleanly(text: str) -> None:
    assert_parses_or_positioned_error(text)
