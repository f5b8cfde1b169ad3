"""The house rule of docs/architecture.md: each floor imports only its own floor and the floors
below it, the checker imports only the model and the trajectory, and the discrete core
(robomove.mapf) nothing of scenarios. Imports are read with `ast`, inside functions too."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "robomove"

FLOORS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "foundation",
        (
            "robomove",
            "robomove.errors",
            "robomove.limits",
            "robomove.model",
            "robomove.resources",
            "robomove.fileio",
            "robomove.geometry",
            "robomove.trajectory",
            "robomove.progress",
        ),
    ),
    ("language", ("robomove.dsl", "robomove.validate", "robomove.fmt")),
    ("checker", ("robomove.verify",)),
    (
        "planners",
        (
            "robomove.mapf",
            "robomove.planners",
            "robomove.anyangle",
            "robomove.lowerbound",
        ),
    ),
    ("simulation", ("robomove.simulate",)),
    ("run", ("robomove.results", "robomove.run", "robomove.live")),
    ("outputs", ("robomove.render", "robomove.report", "robomove.benchmark")),
    ("command line", ("robomove.cli", "robomove.__main__")),
)
"""Floors from the ground up; a module belongs to the floor of its longest matching prefix
(``robomove.planners.paper`` is on the planners floor)."""

ONLY: dict[str, tuple[str, ...]] = {
    "robomove.verify": ("robomove.model", "robomove.trajectory", "robomove.errors"),
    "robomove.mapf": ("robomove.mapf",),
}
"""Narrower rules: a module under the key imports only these (and itself): the checker stays
independent of the geometry the planners use; the discrete core knows grids, not scenarios."""


def _matches(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def floor_of(module: str) -> int | None:
    """The floor number of `module` (0: the ground), None when no floor names it."""
    best: tuple[int, int] | None = None
    for k, (_name, prefixes) in enumerate(FLOORS):
        for prefix in prefixes:
            # the package itself (its version) is on the ground, not everything inside it
            hit = module == prefix if prefix == "robomove" else _matches(module, prefix)
            if hit and (best is None or len(prefix) > best[0]):
                best = (len(prefix), k)
    return None if best is None else best[1]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(source: str, module: str, *, is_package: bool = False) -> set[str]:
    """The robomove modules `source` (the text of `module`) imports, at any depth."""
    found: set[str] = set()
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                base = ".".join([*anchor, base] if base else anchor)
            found.add(base)
            for alias in node.names:  # ``from robomove import geometry`` imports a module
                candidate = f"{base}.{alias.name}"
                rel = Path(*candidate.split("."))
                if (ROOT / rel).with_suffix(".py").exists() or (ROOT / rel).is_dir():
                    found.add(candidate)
    return {m for m in found if _matches(m, "robomove")}


def broken_rules(module: str, imported: set[str]) -> list[str]:
    """Each import of `module` that breaks the house rule, in words."""
    own = floor_of(module)
    if own is None:
        return [f"{module} is on no floor: add it to FLOORS and docs/architecture.md"]
    out = []
    for target in sorted(imported):
        if target == module or _matches(target, module):
            continue
        for key, allowed in ONLY.items():
            if _matches(module, key) and not any(_matches(target, a) for a in allowed):
                out.append(f"{module} imports {target}: {key} imports only {', '.join(allowed)}")
        floor = floor_of(target)
        if floor is not None and floor > own:
            out.append(
                f"{module} ({FLOORS[own][0]}) imports {target} ({FLOORS[floor][0]}), a floor above"
            )
    return out


def all_modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts)


@pytest.mark.parametrize("path", all_modules(), ids=lambda p: module_name(p))
def test_imports_keep_the_floors(path: Path) -> None:
    module = module_name(path)
    source = path.read_text(encoding="utf-8")
    imported = imports_of(source, module, is_package=path.name == "__init__.py")
    assert broken_rules(module, imported) == []


def test_the_rule_catches_an_import_from_a_floor_above() -> None:
    assert broken_rules("robomove.model", imports_of("import robomove.cli", "robomove.model"))
    lazy = "def f():\n    from robomove.simulate import simulate\n"
    assert broken_rules("robomove.planners.paper", imports_of(lazy, "robomove.planners.paper"))
    sneaky = "from robomove import geometry\n"
    assert broken_rules("robomove.verify", imports_of(sneaky, "robomove.verify"))
    assert broken_rules("robomove.mapf.lacam", imports_of("from robomove import model", "x.y"))
    relative = "from ..run import Run\n"
    assert (
        broken_rules("robomove.render.raster", imports_of(relative, "robomove.render.raster")) == []
    )  # run is below outputs
    assert broken_rules("robomove.newthing", set())  # every module has a floor
    assert broken_rules("robomove.run", {"robomove.cli.tables"})
    assert not broken_rules("robomove.cli.run", {"robomove.run", "robomove.model"})
