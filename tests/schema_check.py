"""The results JSON contract: validate machine output against docs/results.schema.json."""

from __future__ import annotations

import json
from functools import cache
from pathlib import Path
from typing import Any

from jsonschema import Draft202012Validator

SCHEMA_PATH = Path(__file__).resolve().parent.parent / "docs" / "results.schema.json"


@cache
def schema() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    Draft202012Validator.check_schema(data)
    return data


def _validate(data: Any, definition: str | None) -> None:
    full = schema()
    target = full if definition is None else {"$defs": full["$defs"], "$ref": definition}
    Draft202012Validator(target).validate(data)


def validate_results(data: Any) -> Any:
    """`data` (a parsed ``robomove-results/1`` object) if it keeps the schema; else raises."""
    _validate(data, None)
    return data


def validate_verification(data: Any) -> Any:
    """`data` (a parsed ``robomove-verify/1`` object) if it keeps the schema; else raises."""
    _validate(data, "#/$defs/verification")
    return data


def results_json(text: str) -> Any:
    """Parse the standard output of ``robomove run --json`` and validate it."""
    return validate_results(json.loads(text))
