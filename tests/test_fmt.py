"""The canonical text form: round trips, idempotence, and comment-preserving formatting."""

from __future__ import annotations

import re

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from strategies import scenarios

from robomove import dsl, fmt, resources
from robomove.errors import ScenarioSyntaxError
from robomove.model import Robot, Scenario

NUMBER_RE = re.compile(r"-?[0-9]+(\.[0-9]+)?")


@pytest.mark.parametrize(
    ("value", "text"),
    [
        (20.0, "20"),
        (12.5, "12.5"),
        (-4.0, "-4"),
        (-0.0, "0"),
        (0.1, "0.1"),
        (1e-05, "0.00001"),
        (1e22, "10000000000000000000000"),
        (123456789.125, "123456789.125"),
    ],
)
def test_format_number(value: float, text: str) -> None:
    assert fmt.format_number(value) == text


def test_format_number_refuses_non_finite() -> None:
    with pytest.raises(ValueError):
        fmt.format_number(float("inf"))
    with pytest.raises(ValueError):
        fmt.format_number(float("nan"))


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_format_number_round_trips_every_float(x: float) -> None:
    text = fmt.format_number(x)
    assert NUMBER_RE.fullmatch(text), text
    assert float(text) == x


def test_format_scenario_layout() -> None:
    s = dsl.parse(
        "at 6 add robot 5 (20,440)->(600,20) priority 1\nrobot 0 (20,20) -> (580,420) priority 0\n"
        "block b1 (200,200) 80x40\nwall w1 (100,0)->(100,200)\nplanner lacam\n"
        'workspace 640x480\ntitle "T"\nat 6.5s remove wall w1\n'
    )
    assert fmt.format_scenario(s) == (
        'title "T"\n'
        "workspace 640 x 480\n"
        "planner lacam\n"
        "\n"
        "wall w1 (100,0) -> (100,200)\n"
        "block b1 (200,200) 80 x 40\n"
        "\n"
        "robot 0 (20,20) -> (580,420)\n"
        "\n"
        "at 6 add robot 5 (20,440) -> (600,20) priority 1\n"
        "at 6.5 remove wall w1\n"
    )


def test_format_scenario_escapes_titles_and_refuses_what_cannot_be_written() -> None:
    s = Scenario(workspace=((0.0, 0.0), (9.0, 0.0), (0.0, 9.0)), title='say "hi" \\o/')
    text = fmt.format_scenario(s)
    assert 'title "say \\"hi\\" \\\\o/"' in text
    assert dsl.parse(text, check=False) == s
    with pytest.raises(ValueError):
        fmt.format_scenario(Scenario(workspace=s.workspace, title="two\nlines"))
    with pytest.raises(ValueError):
        fmt.format_scenario(Scenario(workspace=s.workspace, robots=(Robot("a b", (0, 0), (1, 1)),)))


@pytest.mark.slow
@settings(max_examples=150)
@given(scenarios())
def test_round_trip(s: Scenario) -> None:
    text = fmt.format_scenario(s)
    assert dsl.parse(text) == s


@pytest.mark.slow
@settings(max_examples=100)
@given(scenarios())
def test_formatting_is_idempotent(s: Scenario) -> None:
    text = fmt.format_scenario(s)
    assert fmt.format_scenario(dsl.parse(text)) == text
    assert fmt.format_text(text) == text
    assert fmt.format_text(fmt.format_text(text)) == text


# --------------------------------------------------------------------------- format_text


def test_format_text_keeps_comments_order_and_collapses_blank_lines() -> None:
    messy = (
        "\n\n# header\n#no space\n\n\n"
        "robot   0 ( 20 , 20 )->(580,420)   priority 0 # first robot\n"
        "   workspace 640x480\n"
        "\n\n\n"
        '  title   "a # inside a string"   # a real comment\n'
        "at 6s add wall (0,0)->(20,0)\n\n"
        "# trailing comment\n\n\n"
    )
    assert fmt.format_text(messy) == (
        "# header\n"
        "#no space\n"
        "\n"
        "robot 0 (20,20) -> (580,420)  # first robot\n"
        "workspace 640 x 480\n"
        "\n"
        'title "a # inside a string"  # a real comment\n'
        "at 6 add wall (0,0) -> (20,0)\n"
        "\n"
        "# trailing comment\n"
    )
    assert dsl.parse(fmt.format_text(messy)) == dsl.parse(messy)


def test_format_text_of_nothing() -> None:
    assert fmt.format_text("") == ""
    assert fmt.format_text("\n\n  \n") == ""
    assert fmt.format_text("# just this\n") == "# just this\n"


def test_format_text_needs_valid_syntax_only() -> None:
    # a second workspace is a semantic error: fmt still formats, check reports it
    assert (
        fmt.format_text("workspace 1x1\nworkspace  2x2\n") == "workspace 1 x 1\nworkspace 2 x 2\n"
    )
    with pytest.raises(ScenarioSyntaxError):
        fmt.format_text("workspace 1 x 1\nrobots 0\n")


def test_bundled_scenarios_format_to_the_same_scenario() -> None:
    for path in resources.bundled_scenarios():
        text = path.read_text()
        once = fmt.format_text(text, file=str(path))
        assert dsl.parse(once) == dsl.parse(text)
        assert fmt.format_text(once) == once
        assert once.count("#") == text.count("#")


def test_bundled_scenarios_are_formatted_except_the_tour() -> None:
    for path in resources.bundled_scenarios():
        text = path.read_text()
        if path.name == "tour.rmv":  # shows the `6.5s` and `12 s` spellings on purpose
            assert fmt.format_text(text) != text
        else:
            assert fmt.format_text(text) == text, path


@st.composite
def messy_renderings(draw: st.DrawFn) -> tuple[Scenario, str]:
    """A scenario and a valid but badly laid-out text of it (spacing, order, comments)."""
    s = draw(scenarios(max_robots=5, max_events=4))
    lines = [ln for ln in fmt.format_scenario(s).splitlines() if ln]
    groups: dict[str, list[str]] = {}
    for ln in lines:
        groups.setdefault(ln.split()[0], []).append(ln)
    # interleave the groups, keeping each group's own order (that order is meaningful)
    queues = list(groups.values())
    out: list[str] = []
    while queues:
        q = draw(st.sampled_from(queues))
        out.append(q.pop(0))
        if not q:
            queues.remove(q)
    noisy: list[str] = []
    for ln in out:
        if ln.startswith("title"):  # no noise inside the string
            noisy.append(ln)
            continue
        if draw(st.booleans()):
            ln = ln.replace(",", draw(st.sampled_from([" , ", ",  ", "\t,"])))
        if draw(st.booleans()):
            ln = ln.replace(" -> ", draw(st.sampled_from(["->", "  ->\t", "-> "])))
        if draw(st.booleans()):
            ln = re.sub(r"(\d) x (-?\d)", r"\1x\2", ln)
        if ln.startswith("at ") and draw(st.booleans()):
            ln = re.sub(r"^at (\S+)", r"at \1" + draw(st.sampled_from(["s", " s"])), ln)
        ln = draw(st.sampled_from(["", " ", "\t"])) + ln
        if draw(st.booleans()):
            ln += draw(st.sampled_from(["  # note", "#x", "   "]))
        noisy.append(ln)
        if draw(st.integers(0, 4)) == 0:
            noisy.append(draw(st.sampled_from(["", "# comment", "   "])))
    return s, "\n".join(noisy) + draw(st.sampled_from(["", "\n", "\n\n"]))


@pytest.mark.slow
@settings(max_examples=100)
@given(messy_renderings())
def test_format_text_keeps_the_meaning_of_messy_files(case: tuple[Scenario, str]) -> None:
    s, text = case
    assert dsl.parse(text) == s
    formatted = fmt.format_text(text)
    assert dsl.parse(formatted) == s
    assert fmt.format_text(formatted) == formatted
    assert formatted.count("#") == text.count("#")
