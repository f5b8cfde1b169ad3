"""Hypothesis strategies for the lattice planners: scenarios that are solvable by construction.

A scenario is drawn on a 20 px lattice: a rectangular or L-shaped (rectilinear) workspace,
blocks on lattice cells and thin walls along cell boundaries, robots on distinct nodes. The
goals are where a random walk of valid joint moves (robomove.mapf.graph's rules) takes the starts,
so a plan is known to exist. Some robots start or end a few pixels off the lattice (on a
point that rounds back to their node and whose square stays clear), some have their own
speed. Event variants keep solvability: removing robots or obstacles (every joint move is
reversible, so any configuration reached from the starts can still reach the goals, and
dropping robots or obstacles only removes constraints), or adding robots to an obstacle-free
workspace (a 2-connected grid that is not a cycle, with at least two free cells left: every
arrangement is reachable by single-robot moves).
"""

from __future__ import annotations

import random
from dataclasses import dataclass

import numpy as np
from hypothesis import strategies as st

from robomove import geometry
from robomove.mapf.conflict import step_violations
from robomove.mapf.graph import GridGraph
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
from robomove.planners.roadmap import Lattice, build_lattice

PITCH = 20.0


@dataclass(frozen=True)
class Generated:
    """A generated scenario and what the generator knows about it."""

    scenario: Scenario
    walk_steps: int


def _workspace(rnd: random.Random, cols: int, rows: int, shape: str) -> tuple[Point, ...]:
    w, h = cols * PITCH, rows * PITCH
    if shape == "rect":
        return ((0.0, 0.0), (w, 0.0), (w, h), (0.0, h))
    nw = rnd.randint(1, cols - 2) * PITCH  # arms stay at least two cells wide
    nh = rnd.randint(1, rows - 2) * PITCH
    corner = rnd.randrange(4)
    if corner == 0:  # notch at the bottom right
        return ((0.0, 0.0), (w, 0.0), (w, h - nh), (w - nw, h - nh), (w - nw, h), (0.0, h))
    if corner == 1:  # bottom left
        return ((0.0, 0.0), (w, 0.0), (w, h), (nw, h), (nw, h - nh), (0.0, h - nh))
    if corner == 2:  # top right
        return ((0.0, 0.0), (w - nw, 0.0), (w - nw, nh), (w, nh), (w, h), (0.0, h))
    return ((nw, 0.0), (w, 0.0), (w, h), (0.0, h), (0.0, nh), (nw, nh))  # top left


def random_walk_plan(
    graph: GridGraph, starts: list[int], steps: int, rnd: random.Random
) -> list[list[int]]:
    """A valid plan of `steps` random joint moves from `starts`, one row per step (movers that
    would break a rule are made to wait, one at a time, until the step is valid)."""
    cur = list(starts)
    rows = [list(cur)]
    nbr = graph.neighbors.tolist()
    for _ in range(steps):
        nxt = [rnd.choice([v, *[w for w in nbr[v] if w >= 0]]) for v in cur]
        while step_violations(graph, np.asarray(cur), np.asarray(nxt)):
            movers = [i for i in range(len(cur)) if nxt[i] != cur[i]]
            i = rnd.choice(movers)
            nxt[i] = cur[i]  # all waiting is always valid, so this ends
        cur = nxt
        rows.append(list(cur))
    return rows


def random_walk(graph: GridGraph, starts: list[int], steps: int, rnd: random.Random) -> list[int]:
    """Where `steps` random valid joint moves take the agents (`random_walk_plan`'s end)."""
    return random_walk_plan(graph, starts, steps, rnd)[-1]


def _offset(
    lattice: Lattice, node_xy: Point, size: float, others: list[Point], rnd: random.Random
) -> Point:
    """A point a few pixels off the node that rounds back to it, with its square and leg clear
    and overlapping none of `others`; the node itself when the draw does not fit.

    With robots as large as the pitch any offset below half a pitch is fine (rounding keeps
    squares that do not overlap on distinct nodes, and their legs apart). With smaller robots
    that is not so (two squares touching at a corner can have legs that cross), so the point
    stays within the node's own pitch x pitch cell, where legs never meet.
    """
    half = int(PITCH / 2) - 1
    lo, hi = (-half, half) if size >= PITCH else (0, min(half, int(PITCH - size)))
    p = (node_xy[0] + rnd.randint(lo, hi), node_xy[1] + rnd.randint(lo, hi))
    if not lattice.leg_clear(node_xy, p):
        return node_xy
    if any(geometry.square_overlaps_square(p, q, size) for q in others):
        return node_xy
    return p


@st.composite
def solvable_scenarios(
    draw: st.DrawFn,
    *,
    max_robots: int = 30,
    obstacles: bool = True,
    off_lattice: bool = True,
    speeds: bool = True,
    events: str = "none",
) -> Generated:
    """A scenario with a known solution (see the module docstring).

    `events`: "none"; "remove" (robots and obstacles removed while it runs); "add" (robots
    added to an obstacle-free workspace, and some removed); "any" (removals, and walls and
    blocks added on random cells: no longer solvable for sure, only valid).
    """
    rnd = draw(st.randoms(use_true_random=False))
    cols = draw(st.integers(3, 9))
    rows = draw(st.integers(3, 9))
    shape = draw(st.sampled_from(["rect", "L"])) if min(cols, rows) >= 4 else "rect"
    size = draw(st.sampled_from([20.0, 20.0, 15.0, 10.0]))
    polygon = _workspace(rnd, cols, rows, shape)
    base = Scenario(workspace=polygon, robot_size_setting=size, grid_setting=PITCH)
    blocks: list[Block] = []
    walls: list[Wall] = []
    if obstacles and events != "add":
        for k in range(draw(st.integers(0, 4))):
            c, r = rnd.randrange(cols), rnd.randrange(rows)
            w = rnd.choice([1, 1, 2])
            blocks.append(Block(f"b{k}", (c * PITCH, r * PITCH), (w * PITCH, PITCH)))
        for k in range(draw(st.integers(0, 4))):
            c, r = rnd.randrange(1, cols), rnd.randrange(rows)
            if rnd.random() < 0.5:
                walls.append(Wall(f"w{k}", ((c * PITCH, r * PITCH), (c * PITCH, (r + 1) * PITCH))))
            else:
                c, r = rnd.randrange(cols), rnd.randrange(1, rows)
                walls.append(Wall(f"w{k}", ((c * PITCH, r * PITCH), ((c + 1) * PITCH, r * PITCH))))
    lattice = build_lattice(base, walls, blocks)
    graph = lattice.graph
    nodes = list(range(graph.num_nodes))
    room = graph.num_nodes - 2 if events == "add" else graph.num_nodes - 1
    n = min(draw(st.integers(2, max_robots)), max(1, room))
    n_added = min(draw(st.integers(1, 3)), max(0, room - n)) if events == "add" else 0
    chosen = rnd.sample(nodes, n)
    steps = draw(st.integers(0, 25))
    goals = random_walk(graph, chosen, steps, rnd) if events != "add" else rnd.sample(nodes, n)
    robots: list[Robot] = []
    start_pts: list[Point] = []
    goal_pts: list[Point] = []
    speed_of = draw(st.booleans()) if speeds else False
    for i in range(n):
        s_xy = lattice.position(chosen[i])
        g_xy = lattice.position(goals[i])
        if off_lattice and rnd.random() < 0.2:
            later = [lattice.position(v) for v in chosen[i + 1 :]]
            s_xy = _offset(lattice, s_xy, size, start_pts + later, rnd)
        if off_lattice and rnd.random() < 0.2:
            later = [lattice.position(v) for v in goals[i + 1 :]]
            g_xy = _offset(lattice, g_xy, size, goal_pts + later, rnd)
        start_pts.append(s_xy)
        goal_pts.append(g_xy)
        speed = rnd.choice([10.0, 20.0, 30.0, 45.0]) if speed_of else None
        robots.append(Robot(f"r{i}", s_xy, g_xy, priority=rnd.randint(0, 2), speed=speed))
    evs: list[Event] = []
    if events in ("remove", "any"):
        for name in rnd.sample([r.name for r in robots], rnd.randint(0, min(2, n - 1))):
            evs.append(Event(round(rnd.uniform(0.0, 6.0), 2), RemoveRobot(name)))
        named: list[tuple[str, str]] = [(w.name or "", "wall") for w in walls]
        named += [(b.name or "", "block") for b in blocks]
        for name, kw in rnd.sample(named, min(len(named), rnd.randint(0, 2))):
            action = RemoveObstacle(name, "wall" if kw == "wall" else "block")
            evs.append(Event(round(rnd.uniform(0.0, 6.0), 2), action))
    elif events == "add":
        used = set(chosen) | set(goals)

        def clear_of(v: int, points: list[Point]) -> bool:
            # the original robots' starts and goals may be off their nodes: an added robot's
            # start must not overlap them (the language forbids overlapping starts) and its
            # goal must not overlap theirs, or it could never park (found by review)
            xy = lattice.position(v)
            return not any(geometry.square_overlaps_square(xy, q, size) for q in points)

        free = [v for v in nodes if v not in used and clear_of(v, start_pts + goal_pts)]
        rnd.shuffle(free)
        goal_free = [v for v in nodes if v not in set(goals) and clear_of(v, goal_pts)]
        rnd.shuffle(goal_free)
        for k in range(n_added):
            if not free:
                break
            s_node = free.pop()
            g_node = next((v for v in goal_free if v != s_node), None)
            if g_node is None:
                break
            goal_free.remove(g_node)
            if g_node in free:
                free.remove(g_node)
            rob = Robot(f"a{k}", lattice.position(s_node), lattice.position(g_node))
            evs.append(Event(round(rnd.uniform(0.5, 6.0), 2), AddRobot(rob)))
        for name in rnd.sample([r.name for r in robots], rnd.randint(0, min(1, n - 1))):
            evs.append(Event(round(rnd.uniform(0.0, 6.0), 2), RemoveRobot(name)))
    if events == "any":
        for k in range(rnd.randint(1, 3)):
            c, r = rnd.randrange(cols), rnd.randrange(rows)
            at = round(rnd.uniform(0.0, 6.0), 2)
            pts = start_pts + goal_pts  # an obstacle on a start or goal makes it invalid
            if rnd.random() < 0.5:
                blk = Block(f"nb{k}", (c * PITCH, r * PITCH), (PITCH, PITCH))
                if not any(geometry.square_meets_rect(q, size, blk.bounds) for q in pts):
                    evs.append(Event(at, AddBlock(blk)))
            else:
                a, b = (c * PITCH, r * PITCH), ((c + 1) * PITCH, r * PITCH)
                if not any(geometry.square_meets_segment(q, size, a, b) for q in pts):
                    evs.append(Event(at, AddWall(Wall(f"nw{k}", (a, b)))))
    evs.sort(key=lambda e: e.time)
    scenario = Scenario(
        workspace=polygon,
        walls=tuple(walls),
        blocks=tuple(blocks),
        robots=tuple(robots),
        events=tuple(evs),
        robot_size_setting=size,
        grid_setting=PITCH,
    )
    return Generated(scenario, steps)


@st.composite
def small_grid_graphs(
    draw: st.DrawFn,
    max_side: int = 7,
    *,
    min_rows: int = 2,
    max_rows: int | None = None,
    max_cols: int | None = None,
) -> GridGraph:
    """A grid of min_rows..max_rows x 2..max_cols cells (both at most max_side by default) with
    random blocked cells (every third cell kept free, so the graph is never empty) and either
    follow rule: the graphs of the discrete tests."""
    rows = draw(st.integers(min_rows, max_side if max_rows is None else max_rows))
    cols = draw(st.integers(2, max_side if max_cols is None else max_cols))
    cells = rows * cols
    free = np.array(draw(st.lists(st.booleans(), min_size=cells, max_size=cells)))
    free = free.reshape(rows, cols) | (np.arange(cells).reshape(rows, cols) % 3 == 0)
    return GridGraph.from_free(free, right_angle_follow=draw(st.booleans()))
