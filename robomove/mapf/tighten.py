"""Tightening a valid plan without search: every robot as early as the plan's orders allow.

The plan's temporal plan graph keeps each robot's sequence of nodes and each node's sequence of
visitors, and `retime` moves every robot as early as those orders allow (waits nothing forces
disappear, and so do the steps they cost every robot held up behind them); `unloop` first turns
round trips back to a node nobody visited meanwhile into waits. Neither makes any robot arrive
later, and both are numpy passes over the plan. `tighten` repeats the two.
"""

from __future__ import annotations

import time

import numpy as np

from robomove.mapf.conflict import directions, follow_array
from robomove.mapf.graph import GridGraph, IntArray, arrivals

# a generous estimate of a tightening round's seconds per cell of the plan
_ROUND_SECONDS_PER_CELL = 1e-6


def _arrivals(paths: IntArray, goals: IntArray) -> list[int]:
    """Per agent, the step of its final arrival at its goal (robomove.mapf.graph.arrivals)."""
    return arrivals(paths, goals).tolist()  # type: ignore[no-any-return]


def _visits(paths: IntArray) -> tuple[IntArray, IntArray, IntArray, IntArray]:
    """The plan as visits, agent by agent in time order: (agent, node, step of arrival, the
    previous visit of the same node or -1). A visit is a stay at one node; waits are part of it.
    """
    steps = len(paths)
    arrive = np.ones(paths.shape, dtype=bool)
    arrive[1:] = paths[1:] != paths[:-1]
    a_idx, t_idx = np.nonzero(arrive.T)  # agent by agent, in time order
    agent = a_idx.astype(np.int64)
    step = t_idx.astype(np.int64)
    node = paths[step, agent]
    by_node = np.argsort(node * steps + step)
    pred = np.full(len(agent), -1, dtype=np.int64)
    same = node[by_node][1:] == node[by_node][:-1]
    pred[by_node[1:][same]] = by_node[:-1][same]
    return agent, node, step, pred


def retime(graph: GridGraph, paths: IntArray) -> IntArray:
    """The valid plan `paths` with every robot moving as early as the order in which the robots
    visit each node allows (no robot's arrival anywhere is later than in `paths`).

    The plan's temporal plan graph: each robot keeps its sequence of nodes, and each node its
    sequence of visitors; a robot enters a node once the previous visitor has left it, in the
    same step when following it is allowed by the conflict rules for those two moves (not a
    swap; with strict rules only straight on), else a step later. The earliest times that
    meet these constraints (a longest path, computed step by step of the old plan) keep every
    pair of robots apart as the old times did, and are never later than them, since the old
    times meet the constraints too. Waits that nothing forces disappear, and so do the steps
    they cost every robot held up behind them. The input is returned when it does not look
    valid.
    """
    paths = np.asarray(paths, dtype=np.int64)
    steps, n = paths.shape
    agent, node, step, pred = _visits(paths)
    m = len(agent)
    first = np.ones(m, dtype=bool)
    first[1:] = agent[1:] != agent[:-1]
    has = pred >= 0
    leave = np.where(has, pred + 1, 0)  # the previous visitor's next visit: it has left then
    if np.any(has & ((leave >= m) | (agent[np.minimum(leave, m - 1)] != agent[pred]) | first)):
        return paths  # a visit follows one that never ends, or a start shared: not a plan
    came_from = np.roll(node, 1)
    went_to = node[leave]
    # entering as the previous visitor leaves, where the conflict rule lets the mover follow
    # it (robomove.mapf.conflict); other pairs (`has` False) are masked
    leader = directions(graph, node, went_to)
    follower = np.minimum(directions(graph, came_from, node), 3)
    follow = has & follow_array(graph)[leader, follower]
    gap = np.where(follow, 0, 1)
    at = np.zeros(m, dtype=np.int64)  # the new step of arrival of each visit
    by_step = np.argsort(step, kind="stable")
    bounds = np.searchsorted(step[by_step], np.arange(steps + 1))
    for t in range(1, steps):
        group = by_step[bounds[t] : bounds[t + 1]]
        if not len(group):
            continue
        new = at[group - 1] + 1  # never a first visit: those are at step 0
        lv = leave[group]
        held = has[group]
        now = held & (step[lv] == t)  # held up by a visitor that left in this very step
        before = held & ~now
        new[before] = np.maximum(new[before], at[lv[before]] + gap[group[before]])
        at[group] = new
        if now.any():
            # followers in one step (a train, or a rotation with the standard rules): raise
            # each to its leader's time until nothing changes
            g_now, l_now = group[now], lv[now]
            while True:
                raised = np.maximum(at[g_now], at[l_now] + gap[g_now])
                if np.array_equal(raised, at[g_now]):
                    break
                at[g_now] = raised
    horizon = int(at.max()) + 1
    until = np.append(at[1:], horizon)
    last = np.ones(m, dtype=bool)
    last[:-1] = first[1:]
    until[last] = horizon
    out = np.repeat(node, until - at).reshape(n, horizon).T
    return np.ascontiguousarray(out)


def unloop(paths: IntArray) -> IntArray:
    """`paths` with each robot's round trips back to a node that no other robot visited in
    between replaced by a wait there (same times, so the plan stays valid; a robot that came
    back to its goal now stays from its first visit). The trips freed for `retime`: their
    nodes no longer wait for that robot, and it no longer waits for their other visitors."""
    paths = np.asarray(paths, dtype=np.int64)
    steps, _n = paths.shape
    agent, node, step, pred = _visits(paths)
    m = len(agent)
    own = pred >= 0
    own[own] = agent[pred[own]] == agent[own]
    # the first visit of each run of one robot's consecutive visits of a node (pointer jumping)
    root = np.where(own, pred, np.arange(m))
    while True:
        nxt = root[root]
        if np.array_equal(nxt, root):
            break
        root = nxt
    reach = np.arange(m)
    np.maximum.at(reach, root, np.arange(m))
    jump = reach[root] > np.arange(m)  # a later visit of the same run: a round trip from here
    if not jump.any():
        return paths
    out = paths.copy()
    ends = np.searchsorted(agent, np.arange(_n + 1))
    r_l = reach[root].tolist()
    s_l = step.tolist()
    for a in np.unique(agent[jump]).tolist():
        k, end = int(ends[a]), int(ends[a + 1])
        while k < end:
            k2 = r_l[k]
            if k2 > k:
                stop = s_l[k2 + 1] if k2 + 1 < end else steps
                out[s_l[k] : stop, a] = node[k]
                k = k2 + 1
            else:
                k += 1
    return out


def tighten(
    graph: GridGraph,
    paths: IntArray,
    goals: IntArray,
    deadline: float,
    rounds: int = 8,
    min_gain: float = 0.0,
) -> IntArray:
    """`unloop` then `retime`, repeated while the sum of costs falls by more than `min_gain`
    times itself: at most `rounds` times, and no round begun that would likely end after
    `deadline` (a round takes about `_ROUND_SECONDS_PER_CELL` per plan cell, generously)."""
    soc = sum(_arrivals(paths, goals))
    for _ in range(rounds):
        if time.monotonic() + _ROUND_SECONDS_PER_CELL * paths.size >= deadline:
            break
        cand = retime(graph, unloop(paths))
        cost = sum(_arrivals(cand, goals))
        if cost > soc:  # pragma: no cover - retime never delays a robot
            break
        paths = cand
        if soc - cost <= min_gain * soc:
            break
        soc = cost
    return paths
