"""Where the benchmark scripts find MovingAI files.

The repository ships fifteen maps with their first scenario under bench/data/movingai/; the
environment variable ROBOMOVE_MOVINGAI (or a script's `--data DIR`) names a larger copy.
"""

from __future__ import annotations

import os
from pathlib import Path

SHIPPED = Path(__file__).resolve().parent / "data" / "movingai"
ENVIRONMENT = "ROBOMOVE_MOVINGAI"


def movingai_dir() -> Path:
    """The folder named by ROBOMOVE_MOVINGAI when it is set and not empty, else the shipped one."""
    named = os.environ.get(ENVIRONMENT, "")
    return Path(named) if named else SHIPPED
