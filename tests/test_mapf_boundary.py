"""robomove.mapf is the discrete core: it imports nothing of robomove outside itself (no
scenarios, no simulator, no planners' adapters), only the standard library and numpy."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import robomove.mapf

MAPF = Path(robomove.mapf.__file__).resolve().parent


def _imported(path: Path) -> set[str]:
    """The top-level module names a file imports (relative imports as robomove.mapf)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            out.add("robomove.mapf" if node.level else (node.module or ""))
    return out


def _allowed(name: str) -> bool:
    top = name.split(".")[0]
    if name == "robomove.mapf" or name.startswith("robomove.mapf."):
        return True
    return top == "numpy" or top in sys.stdlib_module_names or top == "__future__"


def test_mapf_imports_only_itself_numpy_and_the_standard_library() -> None:
    files = sorted(MAPF.glob("*.py"))
    assert len(files) > 5
    outside = {f.name: sorted(n for n in _imported(f) if not _allowed(n)) for f in files}
    assert {k: v for k, v in outside.items() if v} == {}


def test_the_boundary_check_sees_a_forbidden_import(tmp_path: Path) -> None:
    bad = tmp_path / "bad.py"
    bad.write_text("from robomove.model import Robot\nimport robomove.dsl\nfrom . import graph\n")
    names = _imported(bad)
    assert {n for n in names if not _allowed(n)} == {"robomove.model", "robomove.dsl"}
