"""Planner registry: ``get_planner(name)`` returns a fresh planner object."""

from __future__ import annotations

from robomove.errors import RobomoveError
from robomove.model import PLANNERS
from robomove.planners.base import Planner


def get_planner(name: str, *, refine: float | None = None) -> Planner:
    """The planner called `name` (one of robomove.model.PLANNERS).

    `refine` (lattice planners only) is the most seconds each plan is refined for by large
    neighbourhood search, stopping early only at the lower bound; None: hybrid refines until
    it stops paying and the others not at all (robomove.planners.lattice.solve_on_lattice);
    0: never. Lattice planners come
    wrapped in robomove.anyangle.planner.AnyAnglePlanner, which applies each scenario's `motion`,
    around robomove.planners.diagonal.DiagonalFirst, which tries an 8-connected plan first for
    ``motion any-angle`` scenarios.
    """
    if name == "paper":
        from robomove.planners.paper import PaperPlanner

        return PaperPlanner()
    if name in ("prioritized", "lacam", "hybrid"):
        from robomove.planners import lattice

        cls = {
            "prioritized": lattice.PrioritizedPlanner,
            "lacam": lattice.LacamPlanner,
            "hybrid": lattice.HybridPlanner,
        }[name]
        from robomove.anyangle.planner import AnyAnglePlanner
        from robomove.planners.diagonal import DiagonalFirst

        return AnyAnglePlanner(DiagonalFirst(cls(refine=refine)))
    raise RobomoveError(f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)}")
