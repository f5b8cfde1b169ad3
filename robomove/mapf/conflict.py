"""The conflict rule between two robots' moves in one synchronous step, and plans checked by it.

Moves are encoded by their direction (E, W, S, N of robomove.mapf.graph, STAY for a wait). With
pitch p and robot side s (p >= s) two robots only interact through shared nodes (derived in
docs/planners.md), so a step is valid when

- no two robots end at one node (vertex conflict);
- no two robots swap nodes (edge conflict);
- a robot entering a node that another robot is leaving moves in the same direction as it,
  unless p >= 2 s, the graph's ``right_angle_follow`` (at right angles the squares overlap
  halfway through the step when p < 2 s).

`may_follow` is that rule for a robot entering the node another leaves; `follow_table` is the
same rule as a table indexed by the two directions, which every planner and the refiner read.
"""

from __future__ import annotations

import functools

import numpy as np
import numpy.typing as npt

from robomove.mapf.graph import DIRECTIONS, STAY, GridGraph, IntArray, move_direction

FollowTable = tuple[tuple[bool, ...], ...]


def may_follow(leader: int, follower: int, *, right_angle_follow: bool) -> bool:
    """Whether a robot moving in direction `follower` may enter, in the same step, the node that
    another robot leaves in direction `leader` (STAY: it does not leave).

    >>> from robomove.mapf.graph import E, N, STAY, W
    >>> may_follow(E, E, right_angle_follow=False)  # straight on behind it: a train
    True
    >>> may_follow(N, E, right_angle_follow=False)  # at a right angle, squares wider than p / 2
    False
    >>> may_follow(N, E, right_angle_follow=True)  # at a right angle, p >= 2 s
    True
    >>> may_follow(W, E, right_angle_follow=True)  # head-on: the two swap nodes
    False
    >>> may_follow(STAY, E, right_angle_follow=True)  # it stays: both would end there
    False
    """
    if leader == STAY or leader == follower ^ 1:
        return False
    return leader == follower or right_angle_follow


@functools.cache
def follow_table(*, right_angle_follow: bool) -> FollowTable:
    """``follow_table(...)[leader][follower]`` is `may_follow` under that rule, for `leader`
    in E, W, S, N, STAY and `follower` in E, W, S, N: what the planners' loops read.

    >>> from robomove.mapf.graph import E, S, STAY
    >>> strict = follow_table(right_angle_follow=False)
    >>> strict[E][E], strict[S][E], strict[STAY][E]
    (True, False, False)
    """
    rule = right_angle_follow
    moves = range(len(DIRECTIONS))
    return tuple(
        tuple(may_follow(leader, f, right_angle_follow=rule) for f in moves)
        for leader in (*moves, STAY)
    )


def follow_array(graph: GridGraph) -> npt.NDArray[np.bool_]:
    """`follow_table` of the graph's rule as a (5, 4) boolean array, for whole plans at once."""
    return np.asarray(follow_table(right_angle_follow=graph.right_angle_follow), dtype=bool)


def directions(graph: GridGraph, u: IntArray, v: IntArray) -> IntArray:
    """The direction of each move ``u[k] -> v[k]`` (STAY where u == v); 0 for a pair that is no
    move of the graph (callers mask those)."""
    u = np.asarray(u, dtype=np.int64)
    v = np.asarray(v, dtype=np.int64)
    match = graph.neighbors[u] == v[:, None]
    return np.where(u == v, STAY, np.argmax(match, axis=1)).astype(np.int64)


def step_violations(graph: GridGraph, prev: IntArray, nxt: IntArray) -> list[str]:
    """Every broken rule of one synchronous step ``prev -> nxt`` (empty when valid)."""
    prev = np.asarray(prev)
    nxt = np.asarray(nxt)
    out: list[str] = []
    n = len(prev)
    for i in range(n):
        u, v = int(prev[i]), int(nxt[i])
        if u != v and move_direction(graph, u, v) < 0:
            out.append(f"agent {i}: {u} -> {v} is not a move of the graph")
    uniq, counts = np.unique(nxt, return_counts=True)
    for v in uniq[counts > 1]:
        out.append(f"vertex conflict at node {int(v)}: agents {np.nonzero(nxt == v)[0].tolist()}")
    where_prev = {int(u): i for i, u in enumerate(prev)}
    for i in range(n):
        u, v = int(prev[i]), int(nxt[i])
        if u == v:
            continue
        j = where_prev.get(v)
        if j is None or j == i:
            continue
        if int(nxt[j]) == v:
            continue  # j stays: already a vertex conflict
        if int(nxt[j]) == u:
            out.append(f"swap between agents {i} and {j}")
            continue
        leader = move_direction(graph, v, int(nxt[j]))
        if not may_follow(
            leader, move_direction(graph, u, v), right_angle_follow=graph.right_angle_follow
        ):
            out.append(f"agent {i} follows agent {j} at a right angle into node {v}")
    return out


def plan_violations(graph: GridGraph, paths: IntArray) -> list[str]:
    """Every broken rule of a whole plan (T+1, n): each step checked with `step_violations`."""
    out: list[str] = []
    for t in range(len(paths) - 1):
        out.extend(f"step {t}: {m}" for m in step_violations(graph, paths[t], paths[t + 1]))
    return out


def _plan_shape_error(graph: GridGraph, paths: IntArray) -> str:
    """Why `paths` is no (T+1, n) array of node ids, or ""."""
    if paths.ndim != 2:
        return f"a plan is a (T+1, n) array, got shape {paths.shape}"
    outside = (paths < 0) | (paths >= graph.num_nodes)
    if np.any(outside):
        bad = np.argwhere(outside)[0]
        return (
            f"step {int(bad[0])}: agent {int(bad[1])} is at {int(paths[tuple(bad)])}, "
            "not a node of the graph"
        )
    return ""


def fast_plan_violations(graph: GridGraph, paths: IntArray) -> list[str]:
    """The same list as `plan_violations`, found with numpy one step at a time.

    Each step is screened with array operations (moves of the graph, vertex conflicts, then
    `follow_table` for every robot entering a node another leaves); only the steps that fail
    the screen are explained by `step_violations`, so the messages are exactly those of
    `plan_violations`. Use it for big plans (a thousand agents over hundreds of steps).
    """
    paths = np.asarray(paths, dtype=np.int64)
    if paths.ndim == 2 and (len(paths) < 2 or paths.shape[1] == 0):
        return []
    shape_error = _plan_shape_error(graph, paths)
    if shape_error:
        return [shape_error]
    steps, n = paths.shape
    out: list[str] = []
    screen = _StepScreen(graph, n)
    for t in range(steps - 1):
        if not screen.valid(paths[t], paths[t + 1]):
            out.extend(f"step {t}: {m}" for m in step_violations(graph, paths[t], paths[t + 1]))
    return out


class _StepScreen:
    """The array test of one step that `fast_plan_violations` runs before explaining it."""

    def __init__(self, graph: GridGraph, n: int) -> None:
        self.nbr = graph.neighbors
        self.follow = follow_array(graph)
        self.occ = np.full(graph.num_nodes, -1, dtype=np.int64)
        self.agents = np.arange(n)

    def valid(self, prev: IntArray, nxt: IntArray) -> bool:
        moved = prev != nxt
        match = self.nbr[prev] == nxt[:, None]
        if np.any(moved & ~match.any(axis=1)) or len(np.unique(nxt)) != len(nxt):
            return False
        direction = np.where(moved, np.argmax(match, axis=1), STAY)
        occ = self.occ
        occ[prev] = self.agents
        j = occ[nxt]
        occ[prev] = -1
        entering = moved & (j >= 0) & (j != self.agents)
        if not np.any(entering):
            return True
        return bool(np.all(self.follow[direction[j[entering]], direction[entering]]))
