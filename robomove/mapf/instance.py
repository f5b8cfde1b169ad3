"""One multi-agent instance as the search loops read it: the graph as Python lists, starts,
goals and the distance tables."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from robomove.mapf.graph import GridGraph, IntArray, node_rows


class Instance:
    """Agents ``0..n-1`` with `starts` and `goals` (node ids) on `graph`; ``dist[i, v]`` is the
    distance from v to agent i's goal. ``nbr5[v]`` holds v's four neighbours (-1 where there is
    none) and v itself last, so that ``nbr5[v][d]`` is where the move of direction d (STAY
    included) leads; `nbr` is the same as Python lists for the loops. With `deadline` (a
    time.monotonic() value), GraphTimeout once it has passed while those lists are built."""

    def __init__(
        self,
        graph: GridGraph,
        starts: IntArray,
        goals: IntArray,
        dist: npt.NDArray[np.int32],
        *,
        deadline: float | None = None,
    ) -> None:
        self.graph = graph
        self.n = len(starts)
        self.n_nodes = graph.num_nodes
        self.starts = starts
        self.goals = goals
        self.dist = dist
        self.start_list: list[int] = starts.tolist()
        self.goal_list: list[int] = goals.tolist()
        self.nbr5 = np.concatenate(
            [graph.neighbors, np.arange(self.n_nodes, dtype=np.int64)[:, None]], axis=1
        )
        # the searches' own set-up on this instance looks at `deadline` too (GraphTimeout)
        self.deadline = deadline
        self.nbr: list[list[int]] = node_rows(
            self.nbr5, deadline=deadline, doing="the search's neighbour lists were built"
        )
        self.right_angle_follow = bool(graph.right_angle_follow)
