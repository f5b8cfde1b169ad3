"""MovingAI readers on the shipped files and on malformed ones; the solution text format."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from shipped_data import MOVINGAI

from robomove.benchmark import movingai
from robomove.errors import InputFormatError, RobomoveError

SHIPPED = {
    "empty-8-8": (8, 8, 64, 32),
    "random-32-32-10": (32, 32, 922, 461),
    "room-32-32-4": (32, 32, 682, 341),
    "maze-32-32-2": (32, 32, 666, 333),
    "warehouse-10-20-10-2-1": (161, 63, 5699, 1000),
    "den520d": (256, 257, 28178, 1000),
}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_maps_and_scenarios(name: str) -> None:
    width, height, free, agents = SHIPPED[name]
    grid = movingai.read_map(MOVINGAI / f"{name}.map")
    assert (grid.width, grid.height) == (width, height)
    assert grid.free.shape == (height, width)
    assert int(grid.free.sum()) == free
    scen = movingai.read_scen(MOVINGAI / f"{name}-random-1.scen")
    assert len(scen.agents) == agents
    graph, starts, goals = movingai.instance(grid, scen, min(agents, 50))
    assert graph.num_nodes == free
    assert not graph.right_angle_follow
    first = scen.agents[0]
    assert tuple(graph.cells[starts[0]].tolist()) == first.start
    assert tuple(graph.cells[goals[0]].tolist()) == first.goal
    assert len(np.unique(starts)) == len(starts)


MAP = "type octile\nheight 2\nwidth 3\nmap\n.@.\n..T\n"


def test_parse_small_map() -> None:
    grid = movingai.parse_map(MAP, name="tiny.map")
    assert grid.free.tolist() == [[True, False, True], [True, True, False]]
    graph = movingai.map_to_graph(grid)
    assert graph.num_nodes == 4
    # (0,0) -> E is blocked by '@', (0,0) -> S is (0,1)
    v = int(graph.index[0, 0])
    assert graph.neighbors[v].tolist()[0] == -1
    assert graph.neighbors[v].tolist()[2] == int(graph.index[1, 0])


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        ("type octile\nheight 2\nwidth 3\n.@.\n..T\n", 4, "expected a header line"),
        ("type octile\nheight 2\nwidth 3\n", 3, "no 'map' line"),
        ("type octile\nwidth 3\nmap\n.@.\n..T\n", 3, "no 'height'"),
        ("type octile\nheight x\nwidth 3\nmap\n.@.\n..T\n", 2, "positive integer"),
        ("type octile\nheight 2\nwidth 0\nmap\n.@.\n..T\n", 3, "width must be a positive"),
        ("type octile\nheight 2\nwidth 3\nmap\n.@.\n..\n", 6, "expected 3 characters"),
        ("type octile\nheight 2\nwidth 3\nmap\n.@.\n.?.\n", 6, "unknown terrain"),
        ("type octile\nheight 3\nwidth 3\nmap\n.@.\n...\n", 6, "expected 3 rows"),
        ("type octile\nheight 2\nwidth 3\nmap\n.@.\n...\n...\n", 7, "after the 2 map rows"),
        ("hello\n", 1, "expected a header line"),
    ],
)
def test_malformed_maps(text: str, line: int, needle: str) -> None:
    with pytest.raises(InputFormatError) as info:
        movingai.parse_map(text, name="bad.map")
    diag = info.value.diagnostics[0]
    assert diag.file == "bad.map"
    assert diag.line == line
    assert needle in diag.message


def test_bad_terrain_column() -> None:
    with pytest.raises(InputFormatError) as info:
        movingai.parse_map("type octile\nheight 1\nwidth 4\nmap\n..x.\n", name="b.map")
    assert info.value.diagnostics[0].column == 3
    assert "b.map:5:3" in str(info.value)


SCEN = "version 1\n0\ttiny.map\t3\t2\t0\t0\t2\t0\t4.0\n1\ttiny.map\t3\t2\t1\t1\t0\t1\t1\n"


def test_parse_scen() -> None:
    scen = movingai.parse_scen(SCEN, name="tiny.scen")
    assert [a.start for a in scen.agents] == [(0, 0), (1, 1)]
    assert scen.agents[0].goal == (2, 0)
    assert scen.agents[0].optimal_length == 4.0
    grid = movingai.parse_map(MAP)
    graph, starts, goals = movingai.instance(grid, scen, 1)
    assert len(starts) == 1
    assert int(goals[0]) == int(graph.index[0, 2])


@pytest.mark.parametrize(
    ("text", "line", "needle"),
    [
        ("version 2\n", 1, "version 1"),
        ("", 1, "version 1"),
        ("version 1\n0\ttiny.map\t3\t2\t0\t0\t2\t0\n", 2, "9 tab-separated"),
        ("version 1\n0\ttiny.map\t3\t2\t0\tx\t2\t0\t4\n", 2, "field 6 (start y) must be an"),
        ("version 1\n0\ttiny.map\t3\t2\t0\t0\t2\t0\tz\n", 2, "field 9 (optimal length)"),
        ("version 1\n0\ttiny.map\t3\t2\t0\t0\t3\t0\t4\n", 2, "outside"),
    ],
)
def test_malformed_scen(text: str, line: int, needle: str) -> None:
    with pytest.raises(InputFormatError) as info:
        movingai.parse_scen(text, name="bad.scen")
    diag = info.value.diagnostics[0]
    assert (diag.file, diag.line) == ("bad.scen", line)
    assert needle in diag.message


def test_a_bad_scen_field_is_pointed_at() -> None:
    with pytest.raises(InputFormatError) as info:
        movingai.parse_scen("version 1\n0 tiny.map 3 2 0 0 2 q0 4\n", name="bad.scen")
    diag = info.value.diagnostics[0]
    assert (diag.line, diag.column, diag.width) == (2, 22, 2)
    assert diag.source_line is not None
    assert diag.source_line[diag.column - 1 : diag.column - 1 + diag.width] == "q0"


def test_instance_errors() -> None:
    grid = movingai.parse_map(MAP)
    blocked = movingai.parse_scen("version 1\n0\tt.map\t3\t2\t1\t0\t0\t0\t1\n", name="s")
    with pytest.raises(RobomoveError, match="start \\(1, 0\\) is blocked"):
        movingai.instance(grid, blocked)
    other = movingai.parse_scen("version 1\n0\tt.map\t4\t2\t0\t0\t0\t1\t1\n", name="s")
    with pytest.raises(RobomoveError, match="4 x 2 map"):
        movingai.instance(grid, other)
    with pytest.raises(RobomoveError, match="asked for 5 agents"):
        movingai.instance(grid, movingai.parse_scen(SCEN), 5)


def test_read_files(tmp_path: Path) -> None:
    (tmp_path / "m.map").write_text(MAP)
    (tmp_path / "m.scen").write_text(SCEN)
    assert movingai.read_map(tmp_path / "m.map").name == "m"
    assert len(movingai.read_scen(tmp_path / "m.scen").agents) == 2
    (tmp_path / "bin.map").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(InputFormatError, match="not a text file"):
        movingai.read_map(tmp_path / "bin.map")
    with pytest.raises(RobomoveError, match="cannot read"):
        movingai.read_map(tmp_path / "missing.map")


def test_solution_text_round_trip(tmp_path: Path) -> None:
    graph = movingai.map_to_graph(movingai.parse_map(MAP))
    a, b, c = int(graph.index[1, 0]), int(graph.index[1, 1]), int(graph.index[0, 0])
    paths = np.array([[a, b], [c, b], [c, b]])
    text = movingai.format_solution(graph, paths)
    assert text.splitlines()[0] == "0:(0,1),(1,1),"
    assert text.splitlines()[1] == "1:(0,0),(1,1),"
    assert movingai.parse_solution(text, graph).tolist() == paths.tolist()
    movingai.write_solution(tmp_path / "s.txt", graph, paths)
    assert (tmp_path / "s.txt").read_text() == text
    with pytest.raises(InputFormatError, match="not a free cell"):
        movingai.parse_solution("0:(1,0),\n", graph)
    with pytest.raises(InputFormatError, match="expected '1:'"):
        movingai.parse_solution("0:(0,0),\n2:(0,0),\n", graph)
