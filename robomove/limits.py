"""The limits on input that keep every command within bounded memory and time.

Each limit is derived from what the tool can do on this machine (docs/language.md, "Limits"),
and each can be overridden by an environment variable: ``ROBOMOVE_<NAME>`` with the limit's
name in capitals, for example ``ROBOMOVE_MAX_LATTICE_NODES=50000000``. An override that is not
a positive number is ignored (the default stands).
"""

from __future__ import annotations

import math
import os

# Coordinates, sizes, speeds and times: a billion pixels or seconds; float64 keeps such
# values exact to better than a millionth of a pixel, so every comparison stays meaningful.
MAX_NUMBER = 1e9
# A priority is an integer of at most this magnitude (it fits int64 planners' arithmetic
# with room for sums over a million robots).
MAX_PRIORITY = 10**9
# Digits in one number: a number longer than this is refused before it is converted (Python
# refuses to convert integers of more than 4,300 digits at all).
MAX_DIGITS = 40


def _physical_memory() -> int:
    """Bytes of physical memory (4 GiB when the system does not say)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, OSError, ValueError):
        return 4 << 30


def _override(name: str, default: float) -> float:
    """The limit `name` from ``ROBOMOVE_<NAME>`` when that is a positive number, else `default`."""
    raw = os.environ.get(f"ROBOMOVE_{name.upper()}")
    if raw is None:
        return default
    try:
        value = float(raw)
    except ValueError:
        return default
    return value if value > 0 and math.isfinite(value) else default


def memory_budget() -> float:
    """Bytes one command may plan to use: half the physical memory (the machine is shared)."""
    return _override("memory_budget", _physical_memory() / 2)


def max_input_bytes() -> int:
    """Largest input file read (scenario, trajectory, MovingAI map or scen): 64 MiB.

    A trajectory's JSON takes about eight times its size in memory once parsed, a scenario
    about as much once checked; 64 MiB holds 2 million breakpoints or 1.5 million statements.
    """
    return int(_override("max_input_bytes", 64 << 20))


def max_line_chars() -> int:
    """Longest line of a scenario file: 100,000 characters (a polyline of 6,000 points).

    The lexer holds a line's tokens with about 200 bytes of bookkeeping per character, so this
    bounds one line at about 20 MB.
    """
    return int(_override("max_line_chars", 100_000))


def max_string_chars() -> int:
    """Longest quoted string (a title): 1,000 characters."""
    return int(_override("max_string_chars", 1_000))


def max_json_depth() -> int:
    """Deepest nesting of a trajectory's JSON: the format needs 4 levels; 32 allowed."""
    return int(_override("max_json_depth", 32))


# Bytes a lattice planner spends per lattice cell (masks, the raster of the walls, the graph's
# neighbour table and positions), measured on the shipped MovingAI maps with some margin.
LATTICE_BYTES_PER_NODE = 256
# Bytes per entry of a distance table (int32), one row per robot goal.
DISTANCE_BYTES_PER_ENTRY = 4


def max_lattice_nodes() -> int:
    """Most lattice cells a lattice planner may lay out: 16 million (4,000 x 4,000), fewer
    when the memory budget cannot hold them. Building takes about a second per million."""
    default = min(16e6, memory_budget() / LATTICE_BYTES_PER_NODE)
    return int(_override("max_lattice_nodes", default))


def max_distance_entries() -> int:
    """Most distance-table entries (robots x lattice cells): half the memory budget."""
    default = memory_budget() / 2 / DISTANCE_BYTES_PER_ENTRY
    return int(_override("max_distance_entries", default))


def max_time() -> float:
    """Latest time (seconds) a scenario may need: event times and the time a robot at its
    speed takes to cross the workspace. Trajectories are limited to the same."""
    return _override("max_time", MAX_NUMBER)


__all__ = [
    "DISTANCE_BYTES_PER_ENTRY",
    "LATTICE_BYTES_PER_NODE",
    "MAX_DIGITS",
    "MAX_NUMBER",
    "MAX_PRIORITY",
    "max_distance_entries",
    "max_input_bytes",
    "max_json_depth",
    "max_lattice_nodes",
    "max_line_chars",
    "max_string_chars",
    "max_time",
    "memory_budget",
]
