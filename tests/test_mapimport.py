"""MovingAI maps as scenarios: rectangle merging, geometry of the import, the .rmv round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shipped_data import MOVINGAI

from robomove.benchmark.mapimport import (
    grid_to_scenario,
    import_movingai,
    merge_rectangles,
    rectangles_mask,
    scenario_cells,
    scenario_free,
)
from robomove.errors import InputFormatError, RobomoveError


def write_map(path: Path, rows: list[str]) -> Path:
    text = f"type octile\nheight {len(rows)}\nwidth {len(rows[0])}\nmap\n" + "\n".join(rows) + "\n"
    path.write_text(text, encoding="utf-8")
    return path


def write_scen(
    path: Path, map_name: str, size: tuple[int, int], agents: list[tuple[int, ...]]
) -> Path:
    lines = ["version 1"]
    for sx, sy, gx, gy in agents:
        lines.append(f"0\t{map_name}\t{size[0]}\t{size[1]}\t{sx}\t{sy}\t{gx}\t{gy}\t1.0")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


grids = st.integers(1, 12).flatmap(
    lambda rows: st.integers(1, 12).flatmap(
        lambda cols: st.lists(
            st.lists(st.booleans(), min_size=cols, max_size=cols), min_size=rows, max_size=rows
        )
    )
)


@pytest.mark.slow
@given(grids)
@settings(max_examples=200)
def test_rectangles_partition_the_blocked_cells(cells: list[list[bool]]) -> None:
    blocked = np.array(cells, dtype=bool)
    rects = merge_rectangles(blocked)
    assert np.array_equal(rectangles_mask(rects, blocked.shape), blocked)
    # a partition: the areas add up to the number of blocked cells, so nothing overlaps
    assert sum(w * h for _, _, w, h in rects) == int(blocked.sum())
    for c, r, w, h in rects:
        assert w >= 1 and h >= 1
        assert blocked[r : r + h, c : c + w].all()
    # never more rectangles than horizontal runs of blocked cells
    runs = int(blocked[:, 0].sum() + (blocked[:, 1:] & ~blocked[:, :-1]).sum())
    assert len(rects) <= runs


@pytest.mark.slow
@given(grids, st.sampled_from([10.0, 20.0, 32.0]), st.sampled_from([1.0, 0.75, 0.5, 0.4]))
@settings(max_examples=60)
def test_imported_lattice_is_the_grid(cells: list[list[bool]], size: float, fill: float) -> None:
    """The roadmap robomove builds from the imported geometry is exactly the map's 4-connected
    grid of free cells, whatever the robot's share of a cell: a plan of the scenario is a plan
    of the MovingAI instance. Right-angle following is allowed once a robot fills at most half
    of its cell (the standard MAPF rules)."""
    from robomove.mapf.graph import GridGraph
    from robomove.planners.roadmap import build_lattice

    free = np.array(cells, dtype=bool)
    s = grid_to_scenario(free, robot_size=size * fill, cell=size)
    assert s.grid == size and s.robot_size == size * fill
    assert np.array_equal(scenario_free(s), free)
    lattice = build_lattice(s, s.walls, s.blocks)
    expected = GridGraph.from_free(free)
    got = lattice.graph
    rows, cols = free.shape
    index = np.full((rows, cols), -1, dtype=np.int64)
    r0, c0 = lattice.ky0, lattice.kx0
    gr, gc = got.shape
    index[r0 : r0 + gr, c0 : c0 + gc] = got.index
    assert np.array_equal(index >= 0, free)
    # the same moves: map each node's neighbours to cells and compare
    for v in range(got.num_nodes):
        col, row = got.cells[v]
        u = expected.index[row + r0, col + c0]
        for d in range(4):
            w = got.neighbors[v, d]
            w_cell = None if w < 0 else tuple(got.cells[w] + (c0, r0))
            e = expected.neighbors[u, d]
            e_cell = None if e < 0 else tuple(expected.cells[e])
            assert w_cell == e_cell
    assert got.right_angle_follow is (fill <= 0.5)


def test_rectangles_merge_solid_areas() -> None:
    blocked = np.zeros((10, 10), dtype=bool)
    blocked[2:6, 3:9] = True  # one 6 x 4 block
    blocked[8, :] = True  # one row
    assert sorted(merge_rectangles(blocked)) == [(0, 8, 10, 1), (3, 2, 6, 4)]
    assert merge_rectangles(np.zeros((3, 4), dtype=bool)) == []
    assert merge_rectangles(np.ones((3, 4), dtype=bool)) == [(0, 0, 4, 3)]


def test_grid_to_scenario_geometry() -> None:
    free = np.ones((3, 4), dtype=bool)
    free[1, 1:3] = False
    s = grid_to_scenario(free, [((0, 0), (3, 2)), ((3, 0), (0, 2))], robot_size=10, title="t")
    assert s.workspace_size == (40.0, 30.0)
    assert s.workspace == ((0.0, 0.0), (40.0, 0.0), (40.0, 30.0), (0.0, 30.0))
    assert s.robot_size == 10.0
    assert [b.bounds for b in s.blocks] == [(10.0, 10.0, 30.0, 20.0)]
    assert [(r.name, r.start, r.goal) for r in s.robots] == [
        ("0", (0.0, 0.0), (30.0, 20.0)),
        ("1", (30.0, 0.0), (0.0, 20.0)),
    ]
    assert scenario_cells(s) == [((0, 0), (3, 2)), ((3, 0), (0, 2))]
    assert s.title == "t"


@pytest.mark.parametrize(
    ("agents", "message"),
    [
        ([((1, 1), (0, 0))], "start (1, 1) is on a blocked cell"),
        ([((0, 0), (5, 0))], "goal (5, 0) is outside the 3 x 3 map"),
        ([((0, 0), (2, 2)), ((0, 0), (2, 1))], "agents 0 and 1 have the same start (0, 0)"),
        ([((0, 0), (2, 2)), ((1, 0), (2, 2))], "agents 0 and 1 have the same goal (2, 2)"),
    ],
)
def test_grid_to_scenario_rejects_bad_agents(
    agents: list[tuple[tuple[int, int], tuple[int, int]]], message: str
) -> None:
    free = np.ones((3, 3), dtype=bool)
    free[1, 1] = False
    with pytest.raises(RobomoveError, match=message.replace("(", r"\(").replace(")", r"\)")):
        grid_to_scenario(free, agents)


def test_import_files(tmp_path: Path) -> None:
    m = write_map(tmp_path / "tiny.map", ["....", ".@T.", "...."])
    sc = write_scen(
        tmp_path / "tiny-1.scen", "tiny.map", (4, 3), [(0, 0, 3, 2), (3, 0, 0, 2), (0, 1, 3, 1)]
    )
    s = import_movingai(m, sc, agents=2)
    assert s.title == "tiny, tiny-1, 2 agents"
    assert [b.bounds for b in s.blocks] == [(20.0, 20.0, 60.0, 40.0)]
    assert [r.name for r in s.robots] == ["0", "1"]
    assert len(import_movingai(m, sc).robots) == 3
    assert import_movingai(m).robots == ()
    with pytest.raises(RobomoveError, match="asked for 4 agents but the file has 3"):
        import_movingai(m, sc, agents=4)
    other = write_scen(tmp_path / "other.scen", "x.map", (8, 8), [(0, 0, 1, 1)])
    with pytest.raises(RobomoveError, match="is for a 8 x 8 map, but tiny is 4 x 3"):
        import_movingai(m, other)
    bad = tmp_path / "bad.map"
    bad.write_text("type octile\nheight 2\nwidth 3\nmap\n...\n..\n", encoding="utf-8")
    with pytest.raises(InputFormatError):
        import_movingai(bad)


@pytest.mark.parametrize("name", ["random-32-32-10", "den520d", "warehouse-10-20-10-2-1"])
def test_import_shipped_maps(name: str) -> None:
    from robomove.benchmark import movingai

    grid = movingai.read_map(MOVINGAI / f"{name}.map")
    s = import_movingai(MOVINGAI / f"{name}.map", MOVINGAI / f"{name}-random-1.scen", agents=50)
    assert s.workspace_size == (grid.width * 20.0, grid.height * 20.0)
    rects = [
        (
            round(b.corner[0] / 20),
            round(b.corner[1] / 20),
            round(b.size[0] / 20),
            round(b.size[1] / 20),
        )
        for b in s.blocks
    ]
    assert np.array_equal(rectangles_mask(rects, grid.free.shape), ~grid.free)
    blocked = ~grid.free
    runs = int(blocked[:, 0].sum() + (blocked[:, 1:] & ~blocked[:, :-1]).sum())
    assert len(s.blocks) <= runs
    if name != "random-32-32-10":  # solid areas: far fewer blocks than blocked cells
        assert len(s.blocks) * 10 < int(blocked.sum())
    assert len(s.robots) == 50
    from robomove.planners.roadmap import build_lattice

    graph = build_lattice(s, s.walls, s.blocks).graph
    assert graph.num_nodes == int(grid.free.sum())
    assert int((graph.neighbors >= 0).sum()) == int(
        (movingai.map_to_graph(grid).neighbors >= 0).sum()
    )


def test_round_trip_parse_plan_check(tmp_path: Path) -> None:
    """A small map with walls and a door: imported, written as .rmv, parsed back, planned by
    the default planner and judged by the checker."""
    from robomove.dsl import parse
    from robomove.fmt import format_scenario
    from robomove.planners import get_planner
    from robomove.simulate import simulate
    from robomove.verify import verify

    m = write_map(
        tmp_path / "rooms.map",
        ["..@....", "..@....", ".......", "..@@.@@", "......."],
    )
    sc = write_scen(
        tmp_path / "rooms-1.scen",
        "rooms.map",
        (7, 5),
        [(0, 0, 6, 4), (6, 0, 0, 4), (1, 4, 4, 0), (6, 4, 0, 1)],
    )
    scenario = import_movingai(m, sc)
    text = format_scenario(scenario)
    again = parse(text, file="rooms.rmv")
    assert again == scenario
    assert format_scenario(again) == text
    outcome = simulate(again, get_planner("hybrid"), time_limit=10.0, rng=np.random.default_rng(1))
    assert outcome.status == "solved"
    assert verify(again, outcome.trajectory) == []
    for robot in again.robots:
        end = outcome.trajectory.tracks[robot.name].xy[-1]
        assert tuple(end) == robot.goal


def test_agent_errors_name_the_scenario_file() -> None:
    from robomove.benchmark import movingai
    from robomove.benchmark.mapimport import movingai_to_scenario

    grid = movingai.parse_map("type octile\nheight 1\nwidth 3\nmap\n..@\n", name="tiny.map")
    scen = movingai.parse_scen(
        "version 1\n0\ttiny.map\t3\t1\t0\t0\t2\t0\t2\n", name="tiny-random-1.scen"
    )
    with pytest.raises(RobomoveError, match=r"^tiny-random-1: agent 0: goal \(2, 0\) is on a"):
        movingai_to_scenario(grid, scen)
