"""The paper's method (robomove.planners.paper): formulas, DC, virtual paths, whole runs.

Positions in these tests are worked out by hand from section III's formulas; comments show
the arithmetic.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove import geometry
from robomove.model import (
    AddBlock,
    AddRobot,
    AddWall,
    Block,
    Event,
    RemoveObstacle,
    RemoveRobot,
    Robot,
    Scenario,
    Wall,
)
from robomove.planners.paper import (
    Line,
    PaperPlanner,
    dc_collision,
    paper_step,
    waypoint_candidates,
)
from robomove.simulate import RunOutcome, simulate
from robomove.trajectory import Trajectory
from robomove.verify import verify

BOX = ((0.0, 0.0), (640.0, 0.0), (640.0, 480.0), (0.0, 480.0))


def scenario(*robots: Robot, walls: tuple[Wall, ...] = (), **kw: object) -> Scenario:
    return Scenario(workspace=BOX, robots=robots, walls=walls, **kw)  # type: ignore[arg-type]


def run(sc: Scenario, **kw: object) -> RunOutcome:
    return simulate(sc, PaperPlanner(), **kw)  # type: ignore[arg-type]


def points(outcome: RunOutcome, name: str) -> list[tuple[float, float, float]]:
    tr = outcome.trajectory.tracks[name]
    return [
        (float(t), round(float(x), 6), round(float(y), 6))
        for t, (x, y) in zip(tr.times, tr.xy, strict=True)
    ]


def moves(outcome: RunOutcome, name: str) -> list[tuple[float, float]]:
    """The distinct positions a robot visits, in order (waits removed)."""
    out: list[tuple[float, float]] = []
    for _t, x, y in points(outcome, name):
        if not out or out[-1] != (x, y):
            out.append((x, y))
    return out


def robot_overlaps(traj: Trajectory, size: float) -> list[tuple[str, str, float]]:
    """A small local checker: pairs of robots whose squares overlap, with the first time."""
    names = list(traj.tracks)
    found = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            ta, tb = traj.tracks[a], traj.tracks[b]
            times = sorted(set(ta.times.tolist()) | set(tb.times.tolist()) | {traj.end_time})
            for t0, t1 in itertools.pairwise(times):
                p0, p1, q0, q1 = ta.position(t0), ta.position(t1), tb.position(t0), tb.position(t1)
                if None in (p0, p1, q0, q1):
                    continue
                hit = geometry.moving_squares_overlap(p0, p1, q0, q1, size)  # type: ignore[arg-type]
                if hit is not None:
                    found.append((a, b, t0 + hit[0] * (t1 - t0)))
                    break
    return found


def wall_hits(traj: Trajectory, sc: Scenario) -> list[str]:
    out = []
    for name, tr in traj.tracks.items():
        for k in range(len(tr.times) - 1):
            p0, p1 = tuple(tr.xy[k]), tuple(tr.xy[k + 1])
            for w in sc.walls:
                for a, b in w.segments():
                    if geometry.swept_square_meets_segment(p0, p1, sc.robot_size, a, b):
                        out.append(name)
    return out


# --------------------------------------------------------------------------- formulas


@pytest.mark.parametrize(
    ("pos", "target", "expected"),
    [
        # X_inc = 20; L_move = 100 / 20 = 5; Y_inc = 40 / 5 = 8  (forward, downward)
        ((0, 0), (100, 40), (20, 8)),
        # backward, upward: L_move = 100 / 20 = 5, Y_inc = 40 / 5 = 8 upward
        ((100, 100), (0, 60), (80, 92)),
        # forward, upward: L_move = 60 / 20 = 3, Y_inc = 30 / 3 = 10
        ((0, 100), (60, 70), (20, 90)),
        # backward, downward: L_move = 80 / 20 = 4, Y_inc = 40 / 4 = 10
        ((80, 0), (0, 40), (60, 10)),
        # passing the target: 10 px left, the step of 20 ends on it
        ((90, 36), (100, 40), (100, 40)),
        # horizontal
        ((0, 0), (-50, 0), (-20, 0)),
        # X_f == X_i: the step is 20 px along y
        ((0, 0), (0, 60), (0, 20)),
        ((0, 60), (0, 0), (0, 40)),
        # steeper than 45 degrees: 20 px in y, x in proportion (10 / (60 / 20) = 10 / 3)
        ((0, 0), (10, 60), (10 / 3, 20)),
        # exactly 45 degrees is the paper's own case
        ((0, 0), (40, 40), (20, 20)),
    ],
)
def test_paper_step_by_hand(
    pos: tuple[float, float], target: tuple[float, float], expected: tuple[float, float]
) -> None:
    got = paper_step(pos, target, 20)
    assert got == pytest.approx(expected)


coord = st.integers(-400, 400).map(float)


@given(coord, coord, coord, coord, st.sampled_from([10.0, 20.0, 25.0]))
def test_paper_steps_walk_the_straight_line(
    x: float, y: float, tx: float, ty: float, s: float
) -> None:
    """Repeated steps stay on the line, move at most S per axis (S on the major axis until
    the last step) and end on the target after ceil(max(|dx|, |dy|) / S) steps."""
    pos = (x, y)
    n = math.ceil(max(abs(tx - x), abs(ty - y)) / s)
    for k in range(n):
        new = paper_step(pos, (tx, ty), s)
        dx, dy = new[0] - pos[0], new[1] - pos[1]
        assert max(abs(dx), abs(dy)) <= s + 1e-9
        if k < n - 1:
            assert max(abs(dx), abs(dy)) == pytest.approx(s)
        # collinear with the start and the target
        cross = (tx - x) * (new[1] - y) - (ty - y) * (new[0] - x)
        assert abs(cross) <= 1e-6 * (1 + abs(tx - x) + abs(ty - y)) ** 2
        pos = new
    assert pos == pytest.approx((tx, ty))


def test_dc_tests_two_corners_with_inclusive_bounds() -> None:
    # new square [40, 60] x [20, 40]
    assert dc_collision((40, 20), (40, 20), 20)  # same place
    assert dc_collision((40, 20), (50, 30), 20)  # other's (nx, ny) inside
    assert dc_collision((40, 20), (30, 10), 20)  # other's (enx, eny) = (50, 30) inside
    assert dc_collision((40, 20), (60, 20), 20)  # (nx, ny) = (60, 20) on the edge: inclusive
    assert dc_collision((40, 20), (20, 0), 20)  # (enx, eny) = (40, 20): a shared corner
    assert not dc_collision((40, 20), (61, 20), 20)
    # the misses: only the other robot's top-right or bottom-left corner is inside
    assert not dc_collision((40, 20), (50, 10), 20)  # overlap [50, 60] x [20, 30]
    assert not dc_collision((40, 20), (30, 30), 20)  # overlap [40, 50] x [30, 40]
    assert geometry.square_overlaps_square((40, 20), (50, 10), 20)
    assert geometry.square_overlaps_square((40, 20), (30, 30), 20)


@given(coord, coord, coord, coord)
def test_dc_sees_every_overlap_that_covers_a_tested_corner(
    x: float, y: float, nx: float, ny: float
) -> None:
    """DC is exactly "the other's top-left or bottom-right corner in the closed square"."""
    s = 20.0
    inside = lambda px, py: x <= px <= x + s and y <= py <= y + s  # noqa: E731
    assert dc_collision((x, y), (nx, ny), s) == (inside(nx, ny) or inside(nx + s, ny + s))


# --------------------------------------------------------------------------- virtual paths


def test_rule_forward_into_vertical_line() -> None:
    """Forward into a vertical line -> (top x - 20, top y - 20)."""
    sc = scenario(Robot("r", (20, 200), (200, 200)), walls=(Wall("w", ((100, 100), (100, 300))),))
    out = run(sc)
    # waypoint (100 - 20, 100 - 20) = (80, 80); the way there is steep (dx 60, dy -120):
    # 20 px up per step, 10 px right; then 45 degrees down to the goal
    assert moves(out, "r") == [
        (20, 200),
        (30, 180),
        (40, 160),
        (50, 140),
        (60, 120),
        (70, 100),
        (80, 80),
        (100, 100),
        (120, 120),
        (140, 140),
        (160, 160),
        (180, 180),
        (200, 200),
    ]
    assert points(out, "r")[-1] == (12.0, 200, 200)
    assert out.status == "solved"
    # faithful to a fault: from (80, 80) the diagonal step sweeps the square across the
    # line's top end (100, 100); the checker reports it (docs/paper.md, section 6)
    [v] = verify(sc, out.trajectory)
    assert (v.kind, v.subjects) == ("robot-wall", ("r", "w"))
    assert v.time == pytest.approx(6.0)


def test_rule_backward_into_vertical_line() -> None:
    """Backward into a vertical line -> (top x, top y - 20)."""
    sc = scenario(Robot("r", (360, 200), (180, 200)), walls=(Wall("w", ((300, 100), (300, 300))),))
    out = run(sc)
    # waypoint (300, 80): dx -60, dy -120 (steep): 10 px left and 20 px up per step
    assert moves(out, "r") == [
        (360, 200),
        (350, 180),
        (340, 160),
        (330, 140),
        (320, 120),
        (310, 100),
        (300, 80),
        (280, 100),
        (260, 120),
        (240, 140),
        (220, 160),
        (200, 180),
        (180, 200),
    ]


def test_rule_forward_into_horizontal_line() -> None:
    """Forward into a horizontal line -> (right x, y - 20)."""
    sc = scenario(Robot("r", (200, 240), (500, 360)), walls=(Wall("w", ((100, 300), (400, 300))),))
    out = run(sc)
    # waypoint (400, 300 - 20) = (400, 280): L_move = 200 / 20 = 10, Y_inc = 40 / 10 = 4;
    # then to (500, 360): L_move = 5, Y_inc = 80 / 5 = 16
    expected = [(200 + 20 * k, 240 + 4 * k) for k in range(11)]
    expected += [(400 + 20 * k, 280 + 16 * k) for k in range(1, 6)]
    assert moves(out, "r") == expected
    assert wall_hits(out.trajectory, sc) == []
    assert verify(sc, out.trajectory) == []


def test_rule_backward_into_horizontal_line() -> None:
    """Backward into a horizontal line -> (left x - 20, y - 20)."""
    sc = scenario(Robot("r", (380, 240), (100, 360)), walls=(Wall("w", ((200, 300), (400, 300))),))
    out = run(sc)
    # waypoint (200 - 20, 280) = (180, 280): L_move = 10, Y_inc = 4; then 45 degrees
    expected = [(380 - 20 * k, 240 + 4 * k) for k in range(11)]
    expected += [(180 - 20 * k, 280 + 20 * k) for k in range(1, 5)]
    assert moves(out, "r") == expected
    assert wall_hits(out.trajectory, sc) == []
    assert verify(sc, out.trajectory) == []


def test_waypoint_candidates_follow_the_four_rules() -> None:
    v = Line((100, 100), (100, 300))
    h = Line((400, 300), (100, 300))  # end points in either order
    assert waypoint_candidates(v, (20, 200), (200, 200), 20)[0] == (80, 80)
    assert waypoint_candidates(v, (200, 200), (20, 200), 20)[0] == (100, 80)
    assert waypoint_candidates(h, (150, 200), (300, 400), 20)[0] == (400, 280)
    assert waypoint_candidates(h, (350, 200), (50, 400), 20)[0] == (80, 280)
    # extensions: a vertical line's bottom end on the robot's side; a robot below a
    # horizontal line gets the mirror image below it (y instead of y - 20)
    assert waypoint_candidates(v, (20, 200), (200, 200), 20)[1] == (80, 300)
    assert waypoint_candidates(v, (200, 200), (20, 200), 20)[1] == (100, 300)
    assert waypoint_candidates(h, (150, 400), (300, 200), 20)[0] == (400, 300)
    assert waypoint_candidates(h, (350, 400), (50, 200), 20)[0] == (80, 300)


def test_waypoint_outside_the_workspace_uses_the_bottom_end() -> None:
    """A wall hanging from the top edge: (top x - 20, top y - 20) is outside the workspace,
    so the robot goes round the bottom end instead (docs/paper.md)."""
    sc = scenario(Robot("r", (20, 20), (580, 420)), walls=(Wall("w", ((100, 0), (100, 200))),))
    out = run(sc)
    path = moves(out, "r")
    assert (80, 200) in path
    # to (80, 200): dx 60, dy 180 -> 9 steep steps; then on to the goal
    assert path[9] == (80, 200)
    assert path[-1] == (580, 420)
    assert wall_hits(out.trajectory, sc) == []


def test_block_edges_are_boundary_lines() -> None:
    """A block's edges are horizontal and vertical lines: the rules take the robot round it."""
    block = Block("b", (200, 180), (80, 60))  # x 200..280, y 180..240
    sc = Scenario(workspace=BOX, blocks=(block,), robots=(Robot("r", (100, 200), (400, 200)),))
    out = run(sc)
    path = moves(out, "r")
    # forward into the block's left edge (x = 200, top y 180) -> (180, 160); from there the
    # top edge (y 180, right x 280) -> (280, 160); then down to the goal
    assert (180, 160) in path and (280, 160) in path
    assert path[-1] == (400, 200)
    tr = out.trajectory.tracks["r"]
    for k in range(len(tr.times) - 1):
        assert not geometry.swept_square_meets_rect(
            tuple(tr.xy[k]), tuple(tr.xy[k + 1]), 20, block.bounds
        )


def test_removed_wall_drops_its_waypoint() -> None:
    sc = scenario(
        Robot("r", (20, 200), (200, 200)),
        walls=(Wall("w", ((100, 100), (100, 300))),),
        events=(Event(0.5, RemoveObstacle("w")),),
    )
    out = run(sc)
    # first step towards (80, 80) lands on (30, 180) at t = 1; then straight to the goal
    path = moves(out, "r")
    assert path[:2] == [(20, 200), (30, 180)]
    assert path[-1] == (200, 200)
    assert (80, 80) not in path
    assert out.trajectory.obstacles["w"] == [(0.0, 0.5)]


def test_block_added_by_event_is_detoured() -> None:
    sc = scenario(
        Robot("r", (20, 200), (400, 200)),
        events=(Event(1.5, AddBlock(Block("b", (200, 180), (80, 60)))),),
    )
    out = run(sc)
    assert out.raised == {"b": 1.5}
    assert (180, 160) in moves(out, "r")
    assert out.status == "solved"


# --------------------------------------------------------------------------- whole runs


def test_separate_lanes_all_arrive_and_nothing_overlaps() -> None:
    # lanes 40 px apart: DC counts touching as a collision, so touching lanes would block
    robots = tuple(
        Robot(str(i), (20, 20 + 40 * i), (580, 20 + 40 * i), priority=i % 2) for i in range(5)
    )
    robots += (Robot("5", (600, 300), (40, 300), speed=40),)
    sc = scenario(*robots)
    out = run(sc)
    assert out.status == "solved"
    assert out.not_arrived == ()
    assert verify(sc, out.trajectory) == []
    assert robot_overlaps(out.trajectory, 20) == []
    # 560 px in 20 px steps of 1 s each
    assert points(out, "0")[-1] == (28.0, 580, 20)
    # speed 40: 0.5 s per step, 28 steps (the last one 20 px too)
    assert points(out, "5")[-1] == (14.0, 40, 300)
    assert out.trajectory.end_time == 28.0


@pytest.mark.parametrize("first", ["A", "B"])
def test_priority_decides_who_steps_first(first: str) -> None:
    """A at (0, 100) and B at (60, 100) head for each other. Their new squares [20, 40] and
    [40, 60] touch, which DC counts as a collision, but neither new square meets the other's
    old position: whoever steps first (the higher priority) moves, the other stays."""
    sc = scenario(
        Robot("A", (0, 100), (200, 100), priority=int(first == "A")),
        Robot("B", (60, 100), (0, 100), priority=int(first == "B")),
    )
    out = run(sc)
    a1 = out.trajectory.tracks["A"].position(1.0)
    b1 = out.trajectory.tracks["B"].position(1.0)
    if first == "A":
        assert (a1, b1) == ((20, 100), (60, 100))
        assert out.priority == ("A", "B")
    else:
        assert (a1, b1) == ((0, 100), (40, 100))
        assert out.priority == ("B", "A")


def test_two_corner_check_misses_an_overlap_and_the_checker_sees_it() -> None:
    """A steps along y = 20 past B standing at (50, 10). At (40, 20) its square [40, 60] x
    [20, 40] overlaps B's [50, 70] x [10, 30], but B's tested corners (50, 10) and (70, 30)
    are both outside: DC lets A in. At (60, 20) the corner (70, 30) is inside: A stays,
    overlapping, for ever."""
    sc = scenario(Robot("A", (0, 20), (100, 20)), Robot("B", (50, 10), (50, 10)))
    out = run(sc)
    assert moves(out, "A") == [(0, 20), (20, 20), (40, 20)]
    [v] = verify(sc, out.trajectory)
    assert v.kind == "robot-robot" and sorted(v.subjects) == ["A", "B"]
    # A's square reaches x = 50 halfway through its second step: t = 1.5
    assert v.time == pytest.approx(1.5)
    hits = robot_overlaps(out.trajectory, 20)  # the small local check agrees
    assert [(a, b) for a, b, _t in hits] == [("A", "B")]
    assert hits[0][2] == pytest.approx(1.5)
    assert out.status == "incomplete"
    assert out.not_arrived == ("A",)


def test_head_on_deadlock_ends_and_reports_who_did_not_arrive() -> None:
    # t=4: A at 80, B at 120; at t=5 each new square touches the other: DC says stay, for ever
    sc = scenario(Robot("A", (0, 0), (200, 0)), Robot("B", (200, 0), (0, 0)))
    out = run(sc)
    assert out.status == "incomplete"
    assert set(out.not_arrived) == {"A", "B"}
    assert moves(out, "A")[-1] == (80, 0) and moves(out, "B")[-1] == (120, 0)
    assert out.trajectory.end_time == 5.0  # stopped as soon as nobody could ever move
    assert out.stats["deadlock_at"] == 5.0
    assert any("deadlock" in m for _t, m in out.planner_messages)


def test_horizon_ends_a_long_run() -> None:
    sc = scenario(Robot("A", (0, 0), (600, 0)))
    out = run(sc, horizon=10.0)
    assert out.trajectory.end_time == 10.0
    assert points(out, "A")[-1] == (10.0, 200, 0)
    assert out.status == "incomplete"
    assert out.not_arrived == ("A",)


def test_time_limit_zero_is_a_timeout() -> None:
    out = run(scenario(Robot("A", (0, 0), (600, 0))), time_limit=0.0)
    assert out.status == "timeout"


lane_y = st.lists(st.integers(0, 10), min_size=1, max_size=6, unique=True)


@settings(max_examples=30)
@given(lane_y, st.data())
def test_random_separate_lanes_always_arrive_cleanly(lanes: list[int], data: st.DataObject) -> None:
    """Robots on lanes 40 px apart, each going left or right, at any speed: all arrive."""
    robots = []
    for i, lane in enumerate(lanes):
        y = 20.0 + 40 * lane
        x0 = float(data.draw(st.integers(0, 30))) * 20
        x1 = float(data.draw(st.integers(0, 30))) * 20
        speed = data.draw(st.sampled_from([10.0, 20.0, 30.0]))
        robots.append(
            Robot(f"r{i}", (x0, y), (x1, y), priority=data.draw(st.integers(0, 2)), speed=speed)
        )
    sc = scenario(*robots)
    out = run(sc)
    assert out.status == "solved"
    assert verify(sc, out.trajectory) == []
    for r in robots:
        tr = out.trajectory.tracks[r.name]
        assert tuple(tr.xy[-1]) == r.goal
        steps = math.ceil(abs(r.goal[0] - r.start[0]) / 20)
        assert tr.times[-1] == pytest.approx(steps * 20 / (r.speed or 20))
        assert np.all(np.diff(tr.times) > 0)


def test_events_with_the_paper_method() -> None:
    """a steps along y = 0 (x = 20 k at t = k). c is added at 4.5 onto (100, 0), while a is
    moving over it; a wall is added at 2.5 across a's way at x = 70; b is removed at 3."""
    sc = scenario(
        Robot("a", (0, 0), (200, 0)),
        Robot("b", (0, 200), (400, 200)),
        events=(
            Event(2.5, AddWall(Wall("w", ((70, -10), (70, 30))))),
            Event(3.0, RemoveRobot("b")),
            Event(4.5, AddRobot(Robot("c", (100, 0), (100, 300)))),
        ),
    )
    out = run(sc)
    # the wall x = 70 is clear once a's left edge passes 70: t = 3.5
    assert out.raised["w"] == pytest.approx(3.5, abs=1e-6)
    # c's square [100, 120] is clear once a stands at x = 120 (touching): t = 6
    assert out.entered["c"] == pytest.approx(6.0)
    assert out.trajectory.tracks["b"].left == 3.0
    assert out.trajectory.tracks["b"].xy.tolist()[-1] == [60.0, 200.0]
    assert out.status == "solved"
    assert verify(sc, out.trajectory) == []
