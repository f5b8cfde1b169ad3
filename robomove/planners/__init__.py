"""Planner registry: ``get_planner(name)`` returns a fresh planner object."""

from __future__ import annotations

from robomove.errors import RobomoveError
from robomove.model import PLANNERS
from robomove.planners.base import Planner


def get_planner(name: str) -> Planner:
    """The planner called `name` (one of robomove.model.PLANNERS)."""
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
        return cls()
    raise RobomoveError(f"unknown planner {name!r}; choose one of {', '.join(PLANNERS)}")
