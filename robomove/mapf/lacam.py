"""LaCAM: complete search over joint configurations with a PIBT configuration generator.

Follows Okumura, "LaCAM: Search-Based Algorithm for Quick Multi-Agent Pathfinding" (AAAI 2023)
and "Improving LaCAM for Scalable Eventually Optimal Multi-Agent Pathfinding" (IJCAI 2023,
LaCAM*), in the papers' names:

- a *high-level node* holds a configuration (every agent's node), its parent, the agents'
  PIBT priorities and ``order``, and a queue ``tree`` of *low-level nodes*;
- a *low-level node* is a constraint: for the first ``depth`` agents of ``order`` it fixes
  where they go next (``who``/``where`` tuples, immutable);
- each expansion pops one low-level node, pushes its children (the next agent of ``order``
  to each of its candidate nodes that keeps the conflict rule with the agents fixed before),
  and asks the configuration generator (robomove.mapf.pibt) for a successor that respects the
  constraint. New configurations become high-level nodes on the depth-first ``open`` stack;
  known ones are pushed again (LaCAM*'s re-insertion), or now and then the start instead
  (LaCAM3's random restarts, which break PIBT's endless loops near the goals).

Every successor of a configuration is reachable through some constraint (a full-depth
constraint fixes all agents, and the generator returns it when it is valid), so the search is
complete: it ends with a plan when one exists and with "infeasible" when every configuration
reachable from the start has been expanded with all its constraints. Before the search the
agents' paths are spread apart (robomove.mapf.scatter) and PIBT prefers them; the scatter gets
a third of the time left (`ScatterSettings.time_share`).

Configurations are hashed as the bytes of int32 arrays. Distances come from one batched BFS
(robomove.mapf.distances).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from robomove.mapf.conflict import follow_table
from robomove.mapf.distances import DistanceTimeout, distance_table
from robomove.mapf.errors import InvalidInstance
from robomove.mapf.graph import GraphTimeout, GridGraph, IntArray, MapfResult, arrivals
from robomove.mapf.instance import Instance
from robomove.mapf.pibt import Constraint, Pibt
from robomove.mapf.scatter import ScatterSettings, build_scatter

_CHECK_EVERY = 16  # search iterations between looks at the clock

Stats = dict[str, float | int | str]


@dataclass(frozen=True)
class LacamSettings:
    """The search's settings; the defaults are the planners'. Completeness does not depend on
    them."""

    scatter: ScatterSettings = field(default_factory=ScatterSettings)  # the spread before it
    restart_rate: float = 0.01  # the chance that a known configuration restarts from the start
    anytime: bool = False  # LaCAM*: go on improving the first plan until the deadline


@dataclass(eq=False)
class HighLevelNode:
    """A configuration reached by the search (LaCAM's high-level node)."""

    key: bytes  # int32 node ids of the agents, the hash of the configuration
    parent: HighLevelNode | None
    g: int  # LaCAM* cost from the start: agent-steps not spent resting at the goal
    h: int  # sum of the agents' distances to their goals
    priorities: npt.NDArray[np.float64]
    order: list[int]
    tree: deque[Constraint] = field(default_factory=deque)
    neighbors: dict[bytes, HighLevelNode] = field(default_factory=dict)
    pulls: dict[int, int] = field(default_factory=dict)  # agent -> node it is to enter next

    def config(self) -> IntArray:
        return np.frombuffer(self.key, dtype=np.int32).astype(np.int64)


@dataclass
class _Outcome:
    """What a search run found: the goal node (or None), its status and figures."""

    goal: HighLevelNode | None
    status: str
    stats: Stats
    first_paths: IntArray | None = None


class _Search:
    """The state of one LaCAM run: the instance, the generator, the explored configurations."""

    def __init__(self, inst: Instance, rng: np.random.Generator, settings: LacamSettings) -> None:
        self.inst = inst
        self.n = inst.n
        self.goals = inst.goals
        self.rng = rng
        self.settings = settings
        self.pibt = Pibt(inst, rng)
        self.follow = follow_table(right_angle_follow=inst.right_angle_follow)
        self.goal_key = inst.goals.astype(np.int32).tobytes()
        self.agents = np.arange(self.n)

    # ----- high-level nodes -----

    def h_value(self, q: IntArray) -> int:
        return int(self.inst.dist[self.agents, q].sum())

    def root(self) -> HighLevelNode:
        q = self.inst.starts
        d0 = self.inst.dist[self.agents, q].astype(np.float64)
        prio = d0 / max(1, self.inst.n_nodes)
        return self._node(q.astype(np.int32).tobytes(), None, 0, prio, q)

    def _node(
        self,
        key: bytes,
        parent: HighLevelNode | None,
        g: int,
        priorities: npt.NDArray[np.float64],
        q: IntArray,
    ) -> HighLevelNode:
        order = np.argsort(-priorities, kind="stable").tolist()
        node = HighLevelNode(key, parent, g, self.h_value(q), priorities, order)
        node.tree.append((0, (), ()))
        return node

    def child(self, parent: HighLevelNode, key: bytes) -> HighLevelNode:
        """The node of a new configuration `key` generated from `parent`: priorities grow by
        one per step away from the goal and drop to their fraction at it; an agent pulled
        into a swap goes before the agent that stepped aside for it."""
        q = np.frombuffer(key, dtype=np.int32).astype(np.int64)
        at_goal = q == self.goals
        prio = parent.priorities + 1.0
        prio[at_goal] = parent.priorities[at_goal] - np.floor(parent.priorities[at_goal])
        pulls = self.pibt.pulls
        for partner, puller, _ in pulls:
            if not at_goal[partner]:
                prio[partner] = max(prio[partner], prio[puller] + 1.0)
        g = parent.g + self.edge_cost(parent.key, key)
        node = self._node(key, parent, g, prio, q)
        node.pulls = {partner: u for partner, _, u in pulls}
        return node

    def edge_cost(self, key_from: bytes, key_to: bytes) -> int:
        """LaCAM*'s transition cost: agents that are not resting at their goal."""
        a = np.frombuffer(key_from, dtype=np.int32)
        b = np.frombuffer(key_to, dtype=np.int32)
        rest = (a == self.goals) & (b == self.goals)
        return int(self.n - np.count_nonzero(rest))

    # ----- low-level nodes -----

    def compatible(
        self, key: bytes, who: tuple[int, ...], where: tuple[int, ...], u: int, v: int
    ) -> bool:
        """Whether one more agent moving u -> v keeps the conflict rule with the agents that
        `who`/`where` already fix. A constraint that breaks it cannot be completed to a valid
        step, nor can any longer one, so the search need not hold it (completeness is kept:
        every valid step still has its chain of constraints)."""
        nbr = self.inst.nbr
        follow = self.follow
        d_i = nbr[u].index(v)
        for c, w in zip(who, where, strict=True):
            if w == v:
                return False  # both end at v
            qc = _agent_node(key, c)
            if v == qc:  # i enters c's node while c leaves it
                if not follow[nbr[qc].index(w)][d_i]:
                    return False
            elif w == u and not follow[d_i][nbr[qc].index(w)]:
                return False  # c enters u as i leaves it
        return True

    def expand_tree(self, node: HighLevelNode, constraint: Constraint) -> None:
        """Queue the children of `constraint`: the next agent of the order to each of its
        candidate nodes (in random order) that keeps the rule."""
        depth, who, where = constraint
        if depth >= self.n:
            return
        i = node.order[depth]
        u = int(node.config()[i]) if depth == 0 else _agent_node(node.key, i)
        cands = [v for v in self.inst.nbr[u] if v >= 0]
        for k in self.rng.permutation(len(cands)).tolist():
            v = cands[k]
            if self.compatible(node.key, who, where, u, v):
                node.tree.append((depth + 1, (*who, i), (*where, v)))

    def generate(self, node: HighLevelNode, constraint: Constraint) -> bytes | None:
        """PIBT's successor of `node` under `constraint`, or None when there is none this way."""
        q_to = self.pibt.step(node.config(), node.order, node.pulls, constraint)
        if q_to is None:
            return None
        return np.array(q_to, dtype=np.int32).tobytes()

    # ----- the search -----

    def run(self, deadline: float, anytime: bool, t_start: float) -> _Outcome:
        root = self.root()
        explored: dict[bytes, HighLevelNode] = {root.key: root}
        open_: list[HighLevelNode] = [root]
        out = _Outcome(None, "infeasible", {})
        iterations = 0
        while open_:
            iterations += 1
            if iterations % _CHECK_EVERY == 0 and time.monotonic() > deadline:
                out.status = "timeout"
                break
            node = open_[-1]
            if out.goal is None and node.key == self.goal_key:
                self._found(out, node, t_start)
                if not anytime:
                    break
            goal = out.goal
            if (goal is not None and node.g + node.h >= goal.g) or not node.tree:
                open_.pop()
                continue
            self._step(node, root, explored, open_, out.goal, anytime)
        if out.goal is not None:
            out.status = "solved"
        out.stats["iterations"] = iterations
        out.stats["high_level_nodes"] = len(explored)
        out.stats["generated"] = self.pibt.generated
        return out

    def _found(self, out: _Outcome, node: HighLevelNode, t_start: float) -> None:
        out.goal = node
        out.stats["first_seconds"] = time.monotonic() - t_start
        out.first_paths = _backtrack(node)
        out.stats["first_sum_of_costs"] = sum_of_costs(out.first_paths, self.goals)

    def _step(
        self,
        node: HighLevelNode,
        root: HighLevelNode,
        explored: dict[bytes, HighLevelNode],
        open_: list[HighLevelNode],
        goal: HighLevelNode | None,
        anytime: bool,
    ) -> None:
        """One expansion of `node`: its next constraint, the successor it yields, and where
        the search goes on (the new node, the known one re-inserted, or the start)."""
        constraint = node.tree.popleft()
        self.expand_tree(node, constraint)
        key = self.generate(node, constraint)
        if key is None:
            return
        found = explored.get(key)
        if found is None:
            new = self.child(node, key)
            explored[key] = new
            node.neighbors[key] = new
            open_.append(new)
            return
        node.neighbors[key] = found
        if anytime:
            self._rewrite(node, open_, goal)
        restart = self.rng.random() < self.settings.restart_rate
        target = root if restart else found
        if goal is None or target.g + target.h < goal.g:
            open_.append(target)

    def _rewrite(
        self, node: HighLevelNode, open_: list[HighLevelNode], goal: HighLevelNode | None
    ) -> None:
        """LaCAM*: propagate cheaper costs from `node` through the explored graph (Dijkstra
        on the known edges), re-opening improved nodes that may still lead to a better goal."""
        queue: deque[HighLevelNode] = deque([node])
        while queue:
            a = queue.popleft()
            for b in a.neighbors.values():
                g = a.g + self.edge_cost(a.key, b.key)
                if g < b.g:
                    b.g = g
                    b.parent = a
                    queue.append(b)
                    if goal is not None and b.g + b.h < goal.g:
                        open_.append(b)


def _agent_node(key: bytes, i: int) -> int:
    return int.from_bytes(key[4 * i : 4 * i + 4], "little", signed=True)


def _backtrack(node: HighLevelNode) -> IntArray:
    rows: list[IntArray] = []
    cur: HighLevelNode | None = node
    while cur is not None:
        rows.append(cur.config())
        cur = cur.parent
    rows.reverse()
    return np.stack(rows)


def sum_of_costs(paths: IntArray, goals: IntArray) -> int:
    """For each agent, the time step of its final arrival at its goal, summed."""
    return int(arrivals(paths, goals).sum())


def _checked_input(
    graph: GridGraph, starts: IntArray, goals: IntArray
) -> tuple[IntArray, IntArray]:
    """`starts` and `goals` as flat int64 arrays; InvalidInstance for node ids out of range,
    lengths that differ or two agents on one start."""
    starts = np.asarray(starts, dtype=np.int64).reshape(-1)
    goals = np.asarray(goals, dtype=np.int64).reshape(-1)
    n = len(starts)
    if len(goals) != n:
        raise InvalidInstance(f"{n} starts but {len(goals)} goals")
    for label, arr in (("start", starts), ("goal", goals)):
        bad = np.nonzero((arr < 0) | (arr >= graph.num_nodes))[0]
        if len(bad):
            i = int(bad[0])
            raise InvalidInstance(f"agent {i}'s {label} {int(arr[i])} is not a node of the graph")
    uniq, counts = np.unique(starts, return_counts=True)
    if np.any(counts > 1):
        v = int(uniq[counts > 1][0])
        who = np.nonzero(starts == v)[0].tolist()
        raise InvalidInstance(f"agents {who[0]} and {who[1]} start on the same node {v}")
    return starts, goals


def _shared_goal(goals: IntArray) -> str:
    """Why two agents cannot both arrive (one goal node for both), or ""."""
    uniq, counts = np.unique(goals, return_counts=True)
    if not np.any(counts > 1):
        return ""
    v = int(uniq[counts > 1][0])
    who = np.nonzero(goals == v)[0].tolist()
    return f"agents {who[0]} and {who[1]} have the same goal node {v}"


def _unreachable(inst: Instance) -> str:
    """Why some agent cannot reach its goal even alone, or ""."""
    starts, goals = inst.starts, inst.goals
    d0 = inst.dist[np.arange(inst.n), starts]
    if not np.any(d0 < 0):
        return ""
    i = int(np.nonzero(d0 < 0)[0][0])
    cells = inst.graph.cells
    return (
        f"agent {i} cannot reach its goal: no path from {tuple(cells[starts[i]].tolist())}"
        f" to {tuple(cells[goals[i]].tolist())}"
    )


def _scatter(search: _Search, deadline: float, stats: Stats) -> None:
    """Spread the agents' paths before the search, in `ScatterSettings.time_share` of the time
    left."""
    now = time.monotonic()
    inst = search.inst
    settings = search.settings.scatter
    until = now + (deadline - now) * settings.time_share
    scatter = build_scatter(inst, search.rng, until, settings)
    search.pibt.scatter = scatter
    if settings.margin > 0:
        stats["scatter_meetings"] = scatter.meetings
        stats["scatter_rounds"] = scatter.rounds
        stats["scatter_retried"] = scatter.retried
        if scatter.crowded:
            stats["scatter_crowded"] = 1


def _plan(search: _Search, out: _Outcome, stats: Stats) -> MapfResult:
    """The answer of a finished search run."""
    goals = search.goals
    if out.goal is None:
        timeout = out.status == "timeout"
        message = (
            "the deadline passed before a plan was found"
            if timeout
            else "every reachable configuration was searched: no plan exists"
        )
        return MapfResult(
            "timeout" if timeout else "infeasible", None, message=message, stats=stats
        )
    paths = _backtrack(out.goal)
    first = out.first_paths
    if first is not None and sum_of_costs(first, goals) <= sum_of_costs(paths, goals):
        # LaCAM*'s cost (agent-steps away from rest) is not the sum of costs: keep the first
        # plan when the refined one is no better by the final-arrival measure
        paths = first
    stats["sum_of_costs"] = sum_of_costs(paths, goals)
    stats["makespan"] = len(paths) - 1
    return MapfResult("solved", paths, stats=stats)


def solve_lacam(
    graph: GridGraph,
    starts: IntArray,
    goals: IntArray,
    *,
    deadline: float,
    rng: np.random.Generator,
    distances: npt.NDArray[np.int32] | None = None,
    settings: LacamSettings | None = None,
) -> MapfResult:
    """Plan all agents from `starts` to `goals` (node ids) on `graph`, completely.

    Returns "solved" with paths (T+1, n) whose last row is `goals`, "infeasible" (at once, with
    the agent named, when a goal cannot be reached from its start; else when the search space
    is exhausted), or "timeout" when `deadline` (a time.monotonic() value) passes first. With
    `settings.anytime`, LaCAM* goes on improving the first plan until the deadline or until it is
    proven optimal for its cost; stats then carry the first solution's figures too.
    `distances`, if given, is ``robomove.mapf.distances.distance_table(graph, goals)`` computed
    already by the caller. Raises InvalidInstance for malformed input (node ids out of range,
    two agents on one start).
    """
    t_start = time.monotonic()
    starts, goals = _checked_input(graph, starts, goals)
    n = len(starts)
    stats: Stats = {"agents": n}
    if n == 0:
        return MapfResult("solved", np.zeros((1, 0), dtype=np.int64), stats=stats)
    shared = _shared_goal(goals)
    if shared:
        return MapfResult("infeasible", None, message=shared, stats=stats)
    if distances is not None and distances.shape == (n, graph.num_nodes):
        dist = distances
    else:
        try:
            dist = distance_table(graph, goals, deadline=deadline)
        except DistanceTimeout as exc:
            return MapfResult("timeout", None, message=str(exc), stats=stats)
    stats["distance_seconds"] = time.monotonic() - t_start
    try:
        inst = Instance(graph, starts, goals, dist, deadline=deadline)
        search = _Search(inst, rng, LacamSettings() if settings is None else settings)
    except GraphTimeout as exc:  # the per-node set-up of a large graph outlasted the deadline
        return MapfResult("timeout", None, message=str(exc), stats=stats)
    unreachable = _unreachable(inst)
    if unreachable:
        return MapfResult("infeasible", None, message=unreachable, stats=stats)
    stats["lower_bound"] = int(dist[np.arange(n), starts].sum())
    opts = search.settings
    _scatter(search, deadline, stats)
    stats["scatter_seconds"] = time.monotonic() - t_start - float(stats["distance_seconds"])
    out = search.run(deadline, opts.anytime, t_start)
    stats.update(out.stats)
    stats["seconds"] = time.monotonic() - t_start
    return _plan(search, out, stats)


__all__ = ["HighLevelNode", "LacamSettings", "solve_lacam", "sum_of_costs"]
