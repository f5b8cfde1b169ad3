"""Fuzz benchmark: mutated scenario files and mutated trajectory files, zero tracebacks.

Seeds: the bundled scenarios (scenarios/*.rmv) and the trajectories ``robomove run
--trajectory`` writes for them. Each case is a mutation of one seed: byte and line edits
(control characters, markup, NUL, long digit runs, deep brackets, truncation, duplicated or
swapped lines, extreme numbers in place of numbers) for the scenario texts; the same plus
structural edits of the JSON (a value replaced by an extreme one, a key dropped, a robot
duplicated, times reordered) for the trajectories. Every case goes through the library
(``dsl.parse`` with the checks, ``fmt.format_text``, ``Trajectory.loads`` and ``verify`` with
the goals) and, one case in `--cli-every`, through the command line in-process (``check``,
``fmt``, ``verify``), which must answer 0, 1 or 2 and never print a traceback.

A case fails when anything other than a RobomoveError escapes, when the command line prints a
traceback or exits otherwise, or when it takes more than `--case-seconds`. Printed: cases,
failures, the slowest case, wall and CPU seconds, and the peak resident memory.

    .venv/bin/python bench/fuzz_bench.py --cases 5000 --seed 1
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import random
import resource
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"

# Pieces a mutation inserts: what hostile files contain.
NASTY = [
    "\x1b[31m",
    "\x1b]0;title\x07",
    "\x1b[2J",
    "[/bold]",
    "[link=http://x]",
    "\0",
    "\r",
    "\u202e",
    "\ufeff",
    '"',
    "\\",
    "#",
    "->",
    "(",
    ")",
    ",",
    " x ",
    "9" * 5000,
    "-" + "9" * 400,
    "0." + "0" * 400 + "1",
    "1e400",
    "999999999999",
    "1000000000",
    "-1000000000",
    "0.0000001",
    "priority 99999999999999999999",
    "speed 0.0000001",
    "grid 0.000001",
    "robot_size 0.000001",
    "workspace 1000000000 x 1000000000",
    "at 999999999 add robot zz (0,0) -> (20,0)",
    "at 1 remove robot 0",
    "at 0 add wall zz (0,0) -> (1000,1000)",
    "block zz (0,0) 1000000000 x 1000000000",
    "é",
    "\t",
]
NUMBERS = [
    "0",
    "-0",
    "1",
    "-1",
    "0.5",
    "20",
    "1000000000",
    "-1000000000",
    "1000000001",
    "0.000000001",
    "9" * 50,
    "9" * 5000,
]
JSON_VALUES: list[Any] = [
    0,
    -1,
    1e308,
    -1e308,
    -5e20,
    1e21,
    10**30,
    1e-300,
    1e9,
    -1e9,
    "1",
    "[bold]",
    "\x1b[2J",
    None,
    True,
    [],
    {},
    [[0, 0, 0]],
    [0, 0],
    [[[[[0]]]]],
]


def mutate_text(rng: random.Random, text: str) -> str:
    """One to four random edits of `text`."""
    for _ in range(rng.randint(1, 4)):
        text = rng.choice(_TEXT_EDITS)(rng, text)
    return text


def _insert(rng: random.Random, text: str) -> str:
    at = rng.randint(0, len(text))
    return text[:at] + rng.choice(NASTY) + text[at:]


def _delete(rng: random.Random, text: str) -> str:
    if not text:
        return text
    at = rng.randrange(len(text))
    return text[:at] + text[at + rng.randint(1, 20) :]


def _flip(rng: random.Random, text: str) -> str:
    if not text:
        return text
    at = rng.randrange(len(text))
    return text[:at] + chr(rng.randint(0, 0x7F)) + text[at + 1 :]


def _truncate(rng: random.Random, text: str) -> str:
    return text[: rng.randint(0, len(text))]


def _lines(rng: random.Random, text: str) -> str:
    lines = text.split("\n")
    if len(lines) < 2:
        return text
    i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
    choice = rng.randrange(3)
    if choice == 0:
        lines.insert(j, lines[i])  # a duplicated line
    elif choice == 1:
        lines[i], lines[j] = lines[j], lines[i]
    else:
        lines[i] = lines[i] * rng.randint(2, 50)  # a line repeated onto itself
    return "\n".join(lines)


def _number(rng: random.Random, text: str) -> str:
    """Replace one number of the text by an extreme one."""
    import re

    spots = [m.span() for m in re.finditer(r"-?[0-9]+(?:\.[0-9]+)?", text)]
    if not spots:
        return text
    a, b = rng.choice(spots)
    return text[:a] + rng.choice(NUMBERS) + text[b:]


def _brackets(rng: random.Random, text: str) -> str:
    at = rng.randint(0, len(text))
    return text[:at] + rng.choice("([{") * rng.choice((10, 1000, 100_000)) + text[at:]


_TEXT_EDITS: list[Callable[[random.Random, str], str]] = [
    _insert,
    _insert,
    _delete,
    _flip,
    _truncate,
    _lines,
    _number,
    _number,
    _brackets,
]


def mutate_trajectory(rng: random.Random, doc: dict[str, Any]) -> str:
    """A mutated JSON text of the trajectory `doc`: structural edits, then maybe text edits."""
    data = json.loads(json.dumps(doc))
    for _ in range(rng.randint(1, 3)):
        _json_edit(rng, data)
    text = json.dumps(data)
    if rng.random() < 0.3:
        text = mutate_text(rng, text)
    return text


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(value, dict):
        for k, v in value.items():
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(value, list):
        for i, v in enumerate(value[:50]):
            out.extend(_paths(v, (*prefix, i)))
    return out


def _json_edit(rng: random.Random, data: dict[str, Any]) -> None:
    paths = [p for p in _paths(data) if p]
    if not paths:
        return
    path = rng.choice(paths)
    parent: Any = data
    for key in path[:-1]:
        parent = parent[key]
    last = path[-1]
    choice = rng.randrange(5)
    if choice <= 1:
        parent[last] = rng.choice(JSON_VALUES)
    elif choice == 2 and isinstance(parent, dict):
        del parent[last]
    elif choice == 3 and isinstance(parent, list):
        parent.insert(rng.randint(0, len(parent)), json.loads(json.dumps(parent[last])))
    elif isinstance(parent, list) and len(parent) > 1:
        rng.shuffle(parent)


# ------------------------------------------------------------------------------ the cases


@dataclass
class Tally:
    cases: int = 0
    cli_cases: int = 0
    refused: int = 0
    failures: list[str] = field(default_factory=list)
    slowest: tuple[float, str] = (0.0, "")

    def timed(self, label: str, seconds: float, limit: float) -> None:
        if seconds > self.slowest[0]:
            self.slowest = (seconds, label)
        if seconds > limit:
            self.failures.append(f"{label}: took {seconds:.2f} s")


def scenario_case(text: str) -> str:
    """Run one scenario text through the library; 'ok' or 'refused', or raise."""
    from robomove import dsl, fmt
    from robomove.errors import RobomoveError

    try:
        dsl.parse(text, file="fuzz.rmv")
        fmt.format_text(text, file="fuzz.rmv")
    except RobomoveError:
        return "refused"
    return "ok"


def trajectory_case(scenario: Any, text: str) -> str:
    """Run one trajectory text through loading and the checker; 'ok' or 'refused', or raise."""
    from robomove.errors import RobomoveError
    from robomove.trajectory import Trajectory
    from robomove.verify import verify

    try:
        verify(scenario, Trajectory.loads(text, file="fuzz.json"), goals=True)
    except RobomoveError:
        return "refused"
    return "ok"


def cli_case(argv: list[str]) -> str | None:
    """Run the command line in-process; None when it behaved, else what went wrong."""
    from robomove.cli import main

    out, err = io.StringIO(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 2
    if "Traceback" in err.getvalue() or code not in (0, 1, 2):
        return f"exit {code}: {err.getvalue()[-300:]}"
    return None


def seed_trajectories(folder: Path) -> dict[str, Path]:
    """Trajectories of the bundled scenarios, written by ``robomove run --trajectory``."""
    out: dict[str, Path] = {}
    for rmv in sorted(SCENARIOS.glob("*.rmv")):
        target = folder / f"{rmv.stem}.json"
        subprocess.run(
            [
                sys.executable,
                "-m",
                "robomove",
                "run",
                str(rmv),
                "-t",
                "10",
                "--trajectory",
                str(target),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            check=False,
        )
        if target.exists():
            out[rmv.stem] = target
    return out


def run_fuzz(
    *,
    cases: int,
    seed: int,
    cli_every: int,
    case_seconds: float,
    trajectories: dict[str, Path],
    folder: Path,
    report: Callable[[str], None] = print,
) -> Tally:
    """`cases` scenario mutations and `cases` trajectory mutations."""
    from robomove import dsl
    from robomove.trajectory import Trajectory

    rng = random.Random(seed)
    texts = {p.stem: p.read_text(encoding="utf-8") for p in sorted(SCENARIOS.glob("*.rmv"))}
    parsed = {name: dsl.parse(t, file=name) for name, t in texts.items()}
    docs = {name: Trajectory.load(path).to_json() for name, path in trajectories.items()}
    tally = Tally()
    for k in range(cases):
        name = rng.choice(sorted(texts))
        text = mutate_text(rng, texts[name])
        _one(tally, f"scenario {name} #{k}", partial(scenario_case, text), case_seconds, text)
        if cli_every and k % cli_every == 0:
            path = folder / "case.rmv"
            path.write_text(text, encoding="utf-8", errors="surrogatepass")
            for argv in (["check", str(path)], ["fmt", str(path)]):
                _cli(tally, f"{' '.join(argv[:1])} {name} #{k}", argv, text)
        if not docs:
            continue
        tname = rng.choice(sorted(docs))
        jtext = mutate_trajectory(rng, docs[tname])
        scenario = parsed[tname]
        _one(
            tally,
            f"trajectory {tname} #{k}",
            partial(trajectory_case, scenario, jtext),
            case_seconds,
            jtext,
        )
        if cli_every and k % cli_every == 0:
            jpath = folder / "case.json"
            jpath.write_text(jtext, encoding="utf-8", errors="surrogatepass")
            _cli(
                tally,
                f"verify {tname} #{k}",
                ["verify", str(SCENARIOS / f"{tname}.rmv"), str(jpath)],
                jtext,
            )
        if (k + 1) % 1000 == 0:
            report(f"  {k + 1} x 2 cases, {len(tally.failures)} failures")
    return tally


def _one(tally: Tally, label: str, fn: Callable[[], str], limit: float, text: str) -> None:
    tally.cases += 1
    t0 = time.perf_counter()
    try:
        if fn() == "refused":
            tally.refused += 1
    except Exception:  # the point of the benchmark: anything but a RobomoveError is a bug
        tally.failures.append(f"{label}: {traceback.format_exc(limit=-3)}input: {text[:300]!r}")
    tally.timed(label, time.perf_counter() - t0, limit)


def _cli(tally: Tally, label: str, argv: list[str], text: str) -> None:
    tally.cli_cases += 1
    problem = cli_case(argv)
    if problem is not None:
        tally.failures.append(f"{label}: {problem} input: {text[:300]!r}")


def peak_rss_mb() -> float:
    """Peak resident memory of this process, MB (Linux reports kilobytes)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=2000, help="mutations of each kind (2000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--cli-every", type=int, default=20, help="one case in N via the CLI too")
    ap.add_argument("--case-seconds", type=float, default=5.0, help="slowest allowed case")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0, c0 = time.perf_counter(), time.process_time()
        trajectories = seed_trajectories(folder)
        print(f"seed trajectories: {len(trajectories)} ({time.perf_counter() - t0:.1f} s)")
        t0, c0 = time.perf_counter(), time.process_time()
        tally = run_fuzz(
            cases=args.cases,
            seed=args.seed,
            cli_every=args.cli_every,
            case_seconds=args.case_seconds,
            trajectories=trajectories,
            folder=folder,
        )
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    for f in tally.failures[:20]:
        print("FAIL", f)
    print(
        f"cases {tally.cases} (+{tally.cli_cases} through the command line), refused "
        f"{tally.refused}, failures {len(tally.failures)}; slowest {tally.slowest[0]:.3f} s "
        f"({tally.slowest[1]}); wall {wall:.1f} s, CPU {cpu:.1f} s; peak RSS "
        f"{peak_rss_mb():.0f} MB"
    )
    return 1 if tally.failures else 0


if __name__ == "__main__":
    sys.exit(main())
