"""Mutated scenario and trajectory files (bench/fuzz_bench.py's mutations): nothing but a
RobomoveError ever escapes, and the command line never prints a traceback."""

from __future__ import annotations

import importlib.util
import random
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

import pytest

from robomove.cli import main

ROOT = Path(__file__).resolve().parent.parent


def _fuzz() -> ModuleType:
    spec = importlib.util.spec_from_file_location("fuzz_bench", ROOT / "bench" / "fuzz_bench.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["fuzz_bench"] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    return module


FUZZ = _fuzz()
SEEDS = sorted((ROOT / "scenarios").glob("*.rmv"))


@pytest.mark.parametrize("chunk", range(8))
def test_mutated_scenarios_give_located_errors_only(chunk: int) -> None:
    rng = random.Random(1000 + chunk)
    for k in range(30):
        seed = SEEDS[(chunk * 30 + k) % len(SEEDS)]
        text = FUZZ.mutate_text(rng, seed.read_text(encoding="utf-8"))
        assert FUZZ.scenario_case(text) in ("ok", "refused"), text[:200]


@pytest.mark.slow
@pytest.mark.parametrize("chunk", range(4))
def test_mutated_scenarios_through_the_command_line(tmp_path: Path, chunk: int) -> None:
    rng = random.Random(2000 + chunk)
    path = tmp_path / "case.rmv"
    for k in range(10):
        seed = SEEDS[(chunk * 10 + k) % len(SEEDS)]
        path.write_text(
            FUZZ.mutate_text(rng, seed.read_text(encoding="utf-8")), "utf-8", "surrogatepass"
        )
        for argv in (["check", str(path)], ["fmt", str(path)]):
            assert FUZZ.cli_case(argv) is None


@pytest.fixture(scope="module")
def produced(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Trajectories written by ``robomove run --trajectory`` for two bundled scenarios."""
    from robomove import dsl
    from robomove.trajectory import Trajectory

    folder = tmp_path_factory.mktemp("fuzz")
    out: dict[str, Any] = {}
    for name in ("warehouse", "polygon"):
        target = folder / f"{name}.json"
        rmv = ROOT / "scenarios" / f"{name}.rmv"
        assert main(["run", str(rmv), "-t", "10", "--trajectory", str(target)]) in (0, 1)
        out[name] = (dsl.load(rmv), Trajectory.load(target).to_json(), rmv)
    return out


@pytest.mark.slow
@pytest.mark.parametrize("chunk", range(6))
def test_mutated_trajectories_give_located_errors_only(
    produced: dict[str, Any], tmp_path: Path, chunk: int
) -> None:
    rng = random.Random(3000 + chunk)
    names = sorted(produced)
    for k in range(40):
        scenario, doc, rmv = produced[names[k % len(names)]]
        text = FUZZ.mutate_trajectory(rng, doc)
        assert FUZZ.trajectory_case(scenario, text) in ("ok", "refused"), text[:200]
        if k % 8 == 0:
            path = tmp_path / "case.json"
            path.write_text(text, "utf-8", "surrogatepass")
            assert FUZZ.cli_case(["verify", str(rmv), str(path)]) is None


@pytest.mark.slow
def test_the_unmutated_trajectories_are_verified(produced: dict[str, Any]) -> None:
    from robomove.trajectory import Trajectory
    from robomove.verify import verify

    for scenario, doc, _ in produced.values():
        assert verify(scenario, Trajectory.from_json(doc), goals=True) == []
