"""The canonical text form of a scenario.

:func:`format_scenario` writes a Scenario from scratch in the canonical layout (settings,
walls and blocks, robots, events, one blank line between the groups) so that
``parse(format_scenario(s)) == s``. :func:`format_text` is what ``robomove fmt`` runs: it
rewrites every statement of a file in its canonical spelling but keeps the file's own order,
its comments and (collapsed) blank lines, so a user's notes survive formatting.

Canonical spelling: keywords separated by one space, points as ``(x,y)``, sizes as
``W x H``, numbers without a trailing ``.0`` and never in exponent notation, event times
without the ``s``, ``priority`` left out when it is 0.
"""

from __future__ import annotations

import math
import re
import unicodedata
from decimal import Decimal

from robomove.model import (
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
    Wall,
)

_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_-]*|[0-9]+")
# A string literal (skipped) or the comment that starts outside any string.
_COMMENT_RE = re.compile(r"\"(?:[^\"\\\r\n]|\\[\"\\])*\"|(#.*)")


def format_number(x: float) -> str:
    """A number as the language writes it: ``20``, ``12.5``, ``-4``, ``0.00001``.

    The text parses back to exactly the same float.

    >>> format_number(20.0), format_number(12.5), format_number(-4.0), format_number(1e-05)
    ('20', '12.5', '-4', '0.00001')
    """
    if not math.isfinite(x):
        raise ValueError(f"a .rmv number must be finite, not {x!r}")
    if x == int(x):
        return str(int(x))
    text = repr(float(x))
    if "e" in text or "E" in text:
        text = format(Decimal(text), "f")
    return text


def format_point(p: Point) -> str:
    """``(x,y)``."""
    return f"({format_number(p[0])},{format_number(p[1])})"


def format_size(size: tuple[float, float]) -> str:
    """``W x H``."""
    return f"{format_number(size[0])} x {format_number(size[1])}"


def format_name(name: str) -> str:
    """A name, checked to be one the language can read back."""
    if not _NAME_RE.fullmatch(name):
        raise ValueError(f"{name!r} is not a .rmv name (an identifier or a non-negative integer)")
    return name


def format_string(text: str) -> str:
    """A double-quoted string with ``"`` and ``\\`` escaped."""
    if "\n" in text or "\r" in text:
        raise ValueError("a .rmv string cannot hold a line break")
    if any(ch != "\t" and unicodedata.category(ch) == "Cc" for ch in text):
        raise ValueError("a .rmv string cannot hold a control character")
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def format_wall(wall: Wall) -> str:
    name = f" {format_name(wall.name)}" if wall.name is not None else ""
    return f"wall{name} " + " -> ".join(format_point(p) for p in wall.points)


def format_block(block: Block) -> str:
    name = f" {format_name(block.name)}" if block.name is not None else ""
    return f"block{name} {format_point(block.corner)} {format_size(block.size)}"


def format_robot(robot: Robot) -> str:
    text = (
        f"robot {format_name(robot.name)} {format_point(robot.start)} -> {format_point(robot.goal)}"
    )
    if robot.priority != 0:
        text += f" priority {robot.priority}"
    if robot.speed is not None:
        text += f" speed {format_number(robot.speed)}"
    return text


def format_event(event: Event) -> str:
    a = event.action
    if isinstance(a, AddRobot):
        what = "add " + format_robot(a.robot)
    elif isinstance(a, AddWall):
        what = "add " + format_wall(a.wall)
    elif isinstance(a, AddBlock):
        what = "add " + format_block(a.block)
    elif isinstance(a, RemoveRobot):
        what = f"remove robot {format_name(a.name)}"
    else:
        assert isinstance(a, RemoveObstacle)
        what = f"remove {a.keyword} {format_name(a.name)}"
    return f"at {format_number(event.time)} {what}"


def format_workspace(workspace: tuple[Point, ...], size: tuple[float, float] | None) -> str:
    if size is not None:
        return f"workspace {format_size(size)}"
    return "workspace " + " ".join(format_point(p) for p in workspace)


def format_setting(keyword: str, value: object, *, rect: bool = False) -> str:
    """One of the one-value statements (title, workspace, robot_size, speed, grid, planner,
    motion)."""
    if keyword == "title":
        assert isinstance(value, str)
        return f"title {format_string(value)}"
    if keyword == "workspace":
        if rect:
            assert isinstance(value, tuple)
            return format_workspace((), value)
        assert isinstance(value, tuple)
        return format_workspace(value, None)
    if keyword in ("planner", "motion"):
        assert isinstance(value, str)
        return f"{keyword} {value}"
    assert isinstance(value, float | int)
    return f"{keyword} {format_number(value)}"


def format_scenario(s: Scenario) -> str:
    """The canonical text of `s`; ``parse(format_scenario(s)) == s``."""
    head: list[str] = []
    if s.title is not None:
        head.append(f"title {format_string(s.title)}")
    if s.workspace or s.workspace_size is not None:
        head.append(format_workspace(s.workspace, s.workspace_size))
    for key, value in (
        ("robot_size", s.robot_size_setting),
        ("speed", s.speed_setting),
        ("grid", s.grid_setting),
    ):
        if value is not None:
            head.append(f"{key} {format_number(value)}")
    if s.planner_setting is not None:
        head.append(f"planner {s.planner_setting}")
    if s.motion_setting is not None:
        head.append(f"motion {s.motion_setting}")
    groups = [
        head,
        [format_wall(w) for w in s.walls] + [format_block(b) for b in s.blocks],
        [format_robot(r) for r in s.robots],
        [format_event(e) for e in s.events],
    ]
    return "\n\n".join("\n".join(g) for g in groups if g) + "\n"


def _comment(line: str) -> str | None:
    for m in _COMMENT_RE.finditer(line):
        if m.group(1) is not None:
            return m.group(1).rstrip()
    return None


def format_text(text: str, *, file: str = "<scenario>") -> str:
    """`text` with every statement in canonical spelling, in the file's own order, comments
    kept (a trailing comment two spaces after its statement), runs of blank lines collapsed
    to one, and no blank lines at the start or the end.

    Needs only a syntactically valid file (ScenarioSyntaxError otherwise); the semantic checks
    are `robomove check`'s job.
    """
    from robomove import dsl  # dsl imports validate, which needs nothing from here

    parsed = dsl.parse_statements(text, file=file)
    by_line = {st.span.line: st for st in parsed.statements}
    out: list[str] = []
    for number, line in enumerate(parsed.lines, start=1):
        comment = _comment(line)
        st = by_line.get(number)
        if st is not None:
            canonical = _format_item(st.item)
            out.append(canonical + (f"  {comment}" if comment else ""))
        elif comment is not None:
            out.append(comment)
        elif out and out[-1] != "":
            out.append("")
    while out and out[-1] == "":
        out.pop()
    return "\n".join(out) + "\n" if out else ""


def _format_item(item: object) -> str:
    from robomove import dsl

    if isinstance(item, Robot):
        return format_robot(item)
    if isinstance(item, Wall):
        return format_wall(item)
    if isinstance(item, Block):
        return format_block(item)
    if isinstance(item, Event):
        return format_event(item)
    assert isinstance(item, dsl.Setting)
    return format_setting(item.keyword, item.value, rect=item.rect)
