"""Hypothesis strategies for robomove: valid Scenarios, built constructively.

``scenarios()`` draws a scenario that passes every check of the language without filtering:
everything sits on a lattice of pitch ``robot_size`` so that robot squares only ever touch
each other and the walls (walls run along lattice lines), blocks take lattice cells that no
robot uses, every robot gets its own start cell and its own goal cell, and events only remove
what is present at their time.

Valid is not solvable: walls may close a robot off from its goal. Draw small cases with the
keyword arguments (``scenarios(max_robots=3, max_walls=0, max_events=0)``).

Import it from other test files with ``from strategies import scenarios`` (pytest puts the
tests folder on the path).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hypothesis import strategies as st

from robomove.model import (
    PLANNERS,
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
    Wall,
)

# Words of the language that are still fine as names (the contextual lexer only expects a name
# after `robot`, `wall`, `block`).
KEYWORD_NAMES = ("robot", "wall", "block", "speed", "priority", "x", "s", "at", "add", "grid")

identifiers = st.from_regex(r"[A-Za-z_][A-Za-z0-9_-]{0,7}", fullmatch=True)
names = st.one_of(
    identifiers,
    st.integers(min_value=0, max_value=10_000).map(str),
    st.sampled_from(KEYWORD_NAMES),
)
titles = st.text(alphabet=st.characters(blacklist_categories=("Cc", "Cs", "Zl", "Zp")), max_size=30)
# Dyadic robot sizes: their multiples are exact floats, so the lattice stays exact.
ROBOT_SIZES = (20.0, 10.0, 12.5, 7.25, 40.0)
speeds = st.integers(min_value=1, max_value=240).map(lambda k: k / 4)
times = st.integers(min_value=0, max_value=160).map(lambda k: k / 4)


@dataclass
class _Pools:
    """Lattice cells handed out once each: blocks, starts and goals."""

    block_cells: list[tuple[int, int]]
    start_cells: list[tuple[int, int]]
    goal_cells: list[tuple[int, int]]
    robot_names: list[str] = field(default_factory=list)
    obstacle_names: list[str] = field(default_factory=list)


@st.composite
def _polyline(
    draw: st.DrawFn, cols: int, rows: int, pitch: float, ox: float, oy: float
) -> tuple[Point, ...]:
    """An axis-aligned polyline along lattice lines (2 to 4 points, no zero-length segment)."""
    i, j = draw(st.integers(0, cols)), draw(st.integers(0, rows))
    points = [(i, j)]
    horizontal = draw(st.booleans())
    for _ in range(draw(st.integers(1, 3))):
        # step to another lattice line: a non-zero shift, wrapped around the lattice
        if horizontal:
            i = (i + draw(st.integers(1, cols))) % (cols + 1)
        else:
            j = (j + draw(st.integers(1, rows))) % (rows + 1)
        points.append((i, j))
        horizontal = not horizontal
    return tuple((ox + a * pitch, oy + b * pitch) for a, b in points)


@st.composite
def scenarios(
    draw: st.DrawFn, *, max_robots: int = 6, max_walls: int = 4, max_events: int = 6
) -> Scenario:
    """A valid Scenario (passes robomove.validate.check)."""
    size_setting = draw(st.none() | st.sampled_from(ROBOT_SIZES))
    pitch = size_setting if size_setting is not None else 20.0
    cols, rows = draw(st.integers(3, 9)), draw(st.integers(3, 8))
    width, height = cols * pitch, rows * pitch
    shape = draw(st.sampled_from(("rect", "polygon", "L")))
    ox = oy = 0.0
    cells = [(i, j) for i in range(cols) for j in range(rows)]
    workspace: tuple[Point, ...]
    workspace_size: tuple[float, float] | None = None
    if shape == "rect":
        workspace_size = (width, height)
        workspace = ((0.0, 0.0), (width, 0.0), (width, height), (0.0, height))
    else:
        ox = draw(st.integers(-3, 3)) * pitch
        oy = draw(st.integers(-3, 3)) * pitch
        if shape == "polygon":
            corners = [(0, 0), (cols, 0), (cols, rows), (0, rows)]
        else:  # an L: the top-right a x b cells are cut away
            a, b = draw(st.integers(1, cols - 1)), draw(st.integers(1, rows - 1))
            corners = [(0, 0), (cols - a, 0), (cols - a, b), (cols, b), (cols, rows), (0, rows)]
            cells = [(i, j) for (i, j) in cells if not (i >= cols - a and j < b)]
        if draw(st.booleans()):
            corners.reverse()
        start = draw(st.integers(0, len(corners) - 1))
        corners = corners[start:] + corners[:start]
        workspace = tuple((ox + i * pitch, oy + j * pitch) for i, j in corners)

    order = draw(st.permutations(cells))
    n_blocks = draw(st.integers(0, min(3, len(order) // 4)))
    free = order[n_blocks:]
    pools = _Pools(
        block_cells=list(order[:n_blocks]),
        start_cells=list(free),
        goal_cells=list(draw(st.permutations(free))),
    )
    n_robot_names = min(max_robots, len(free))
    all_names = draw(st.lists(names, min_size=n_robot_names, max_size=n_robot_names, unique=True))
    obstacle_names = draw(st.lists(names, max_size=max_walls + n_blocks + 4, unique=True))
    pools.obstacle_names = list(obstacle_names)

    def cell_point(c: tuple[int, int]) -> Point:
        return (ox + c[0] * pitch, oy + c[1] * pitch)

    def new_robot(name: str) -> Robot:
        start = cell_point(pools.start_cells.pop())
        goal = cell_point(pools.goal_cells.pop())
        priority = draw(st.integers(-3, 5) | st.just(0))
        speed = draw(st.none() | speeds)
        return Robot(name, start, goal, priority, speed)

    def obstacle_name() -> str | None:
        named: bool = draw(st.booleans())
        if pools.obstacle_names and named:
            return pools.obstacle_names.pop()
        return None

    def new_wall() -> Wall:
        return Wall(obstacle_name(), draw(_polyline(cols, rows, pitch, ox, oy)))

    def new_block() -> Block:
        i, j = pools.block_cells.pop()
        w = draw(st.integers(1, 4)) * pitch / 4
        h = draw(st.integers(1, 4)) * pitch / 4
        return Block(obstacle_name(), cell_point((i, j)), (w, h))

    n_declared = draw(st.integers(0, n_robot_names))
    robots = [new_robot(all_names.pop()) for _ in range(n_declared)]
    walls = [new_wall() for _ in range(draw(st.integers(0, max_walls)))]
    blocks = [new_block() for _ in range(draw(st.integers(0, len(pools.block_cells))))]

    present_robots = [r.name for r in robots]
    declared: list[Wall | Block] = [*walls, *blocks]
    present_obstacles = [o.name for o in declared if o.name is not None]
    events: list[Event] = []
    for t in sorted(draw(st.lists(times, max_size=max_events))):
        kinds = ["wall"]
        if all_names:
            kinds.append("add robot")
        if pools.block_cells:
            kinds.append("block")
        if present_robots:
            kinds.append("remove robot")
        if present_obstacles:
            kinds.append("remove obstacle")
        kind = draw(st.sampled_from(kinds))
        action: Action
        if kind == "add robot":
            robot = new_robot(all_names.pop())
            present_robots.append(robot.name)
            action = AddRobot(robot)
        elif kind == "wall":
            wall = new_wall()
            if wall.name is not None:
                present_obstacles.append(wall.name)
            action = AddWall(wall)
        elif kind == "block":
            block = new_block()
            if block.name is not None:
                present_obstacles.append(block.name)
            action = AddBlock(block)
        elif kind == "remove robot":
            name = present_robots.pop(draw(st.integers(0, len(present_robots) - 1)))
            action = RemoveRobot(name)
        else:
            name = present_obstacles.pop(draw(st.integers(0, len(present_obstacles) - 1)))
            action = RemoveObstacle(name, draw(st.sampled_from(("wall", "block"))))
        events.append(Event(t, action))

    grid = draw(st.none() | st.integers(1, 3).map(lambda k: k * pitch))
    return Scenario(
        workspace=workspace,
        walls=tuple(walls),
        blocks=tuple(blocks),
        robots=tuple(robots),
        events=tuple(events),
        title=draw(st.none() | titles),
        workspace_size=workspace_size,
        robot_size_setting=size_setting,
        speed_setting=draw(st.none() | speeds),
        grid_setting=grid,
        planner_setting=draw(st.none() | st.sampled_from(PLANNERS)),
    )
