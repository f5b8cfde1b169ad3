"""Files shipped inside the package: the grammar and the bundled scenarios.

In a wheel they live under ``robomove/grammar`` and ``robomove/scenarios``; in a source
checkout (editable install) they are read from the top-level ``grammar/`` and ``scenarios/``.
"""

from __future__ import annotations

from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _find(kind: str, name: str) -> Path:
    for base in (_PACKAGE / kind, _PACKAGE.parent / kind):
        candidate = base / name
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"robomove is missing its bundled file {kind}/{name}")


def grammar_path() -> Path:
    """The path of ``robomove.lark``."""
    return _find("grammar", "robomove.lark")


def scenario_path(name: str = "paper.rmv") -> Path:
    """The path of a bundled scenario (default: the paper's)."""
    return _find("scenarios", name)


def bundled_scenarios() -> list[Path]:
    """Every bundled ``.rmv`` file, sorted by name."""
    for base in (_PACKAGE / "scenarios", _PACKAGE.parent / "scenarios"):
        if base.is_dir():
            return sorted(base.glob("*.rmv"))
    return []
