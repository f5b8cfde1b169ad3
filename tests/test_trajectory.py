"""The trajectory JSON form (robomove-trajectory/1): round trip and malformed input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from robomove.errors import InputFormatError, RobomoveError
from robomove.trajectory import FORMAT, Track, Trajectory

finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@st.composite
def trajectories(draw: st.DrawFn) -> Trajectory:
    names = draw(st.lists(st.text("ab0123_", min_size=1, max_size=4), unique=True, max_size=4))
    tracks = {}
    for name in names:
        n = draw(st.integers(0, 5))
        gaps = draw(st.lists(st.floats(0, 100), min_size=n, max_size=n))
        times = np.cumsum(gaps) if n else np.empty(0)
        xy = np.array(
            draw(st.lists(st.tuples(finite, finite), min_size=n, max_size=n)), dtype=float
        ).reshape(-1, 2)
        left = draw(st.none() | st.floats(0, 1000))
        tracks[name] = Track(name, times, xy, left)
    obstacles = {
        name: [(a, None if b is None else a + b) for a, b in spans]
        for name, spans in draw(
            st.dictionaries(
                st.text("wxyz@0", min_size=1, max_size=3),
                st.lists(st.tuples(st.floats(0, 100), st.none() | st.floats(0, 100)), max_size=3),
                max_size=3,
            )
        ).items()
    }
    return Trajectory(tracks, obstacles, draw(st.floats(0, 1e4)))


@pytest.mark.slow
@settings(max_examples=80)
@given(trajectories())
def test_round_trip(tr: Trajectory) -> None:
    back = Trajectory.loads(tr.dumps())
    assert back.end_time == tr.end_time
    assert back.obstacles == tr.obstacles
    assert list(back.tracks) == list(tr.tracks)
    for name, t in tr.tracks.items():
        b = back.tracks[name]
        assert np.array_equal(b.times, t.times) and np.array_equal(b.xy, t.xy)
        assert b.left == t.left


def test_save_and_load(tmp_path) -> None:
    tr = Trajectory(
        {"a": Track("a", [0, 1], [[0, 0], [20, 0]], left=1.0)}, {"w": [(2.0, None)]}, 3.0
    )
    path = tmp_path / "t.json"
    tr.save(path)
    back = Trajectory.load(path)
    assert back.tracks["a"].left == 1.0 and back.obstacles == {"w": [(2.0, None)]}
    with pytest.raises(RobomoveError):
        Trajectory.load(tmp_path / "missing.json")


def _doc(**over: object) -> str:
    data: dict[str, object] = {
        "format": FORMAT,
        "end_time": 2.0,
        "robots": [{"name": "a", "points": [[0, 0, 0], [1, 20, 0]]}],
        "obstacles": [],
    }
    data.update(over)
    return json.dumps(data)


@pytest.mark.parametrize(
    "text, words",
    [
        ("{", "not valid JSON"),
        ('{"format": "other"}', "not a robomove trajectory"),
        (_doc(robots=[{"name": "a", "points": [[1, 0, 0], [0, 1, 1]]}]), "must not decrease"),
        (_doc(robots=[{"name": "a", "points": [[0, 0]]}]), "points must be a list of [t, x, y]"),
        (_doc(robots=[{"name": "a", "points": "abc"}]), "points must be a list of [t, x, y]"),
        (_doc(robots=5), '"robots" must be a list'),
        ("  \n", "the trajectory file is empty"),
        (_doc(robots=[{"points": [[0, 0, 0]]}]), 'must be an object with "name"'),
        (_doc(robots=[{"name": "a", "points": [[0, 0, 0]]}, {"name": "a", "points": []}]), "twice"),
        (_doc(end_time="soon"), "end_time must be a number"),
        (_doc(obstacles=[{"name": "w", "present": [[3, 1]]}]), "interval"),
        (_doc(obstacles=[{"name": "w", "present": [[None, 1]]}]), "must be a number"),
        (_doc(robots=[{"name": "a", "points": [[0, -5e20, 0]]}]), "beyond ±1e+09 pixels"),
        (_doc(robots=[{"name": "a", "points": [[0, 1e308, 0]]}]), "beyond ±1e+09 pixels"),
        (_doc(robots=[{"name": "a", "points": [[1e300, 0, 0]]}]), "a time lies beyond"),
        (_doc(robots=[{"name": "a", "points": [[0, 10**30, 0]]}]), "beyond ±1e+09 pixels"),
        (_doc(robots=[{"name": "a", "points": [[0, "1", 0]]}]), "points must be numbers"),
        (_doc(robots=[{"name": "a", "points": [[0, True, 0]]}]), "points must be numbers"),
        (_doc(robots=[{"name": "[bold]x", "points": []}]), "is not a name"),
        (_doc(robots=[{"name": "\x1b[2J", "points": []}]), "is not a name"),
        (_doc(robots=[{"name": "a", "left": 1e12, "points": []}]), "left is 1e+12"),
        (_doc(end_time=-1e300), "end_time is -1e+300"),
        ('{"format": "robomove-trajectory/1", "end_time": ' + "9" * 5000 + "}", "digits"),
        ('{"format": "robomove-trajectory/1", "end_time": NaN}', "not a finite number"),
        ('{"format": "robomove-trajectory/1", "end_time": -Infinity}', "not a finite"),
        ('{"format": "robomove-trajectory/1", "end_time": 1e999}', "finite number"),
        ("[" * 100_000 + "]" * 100_000, "nested deeper than 32 levels"),
        ('{"a": ' * 50_000 + "1" + "}" * 50_000, "nested too deeply"),
    ],
)
def test_malformed_input_is_a_clear_error(text: str, words: str) -> None:
    with pytest.raises(InputFormatError) as info:
        Trajectory.loads(text, file="t.json")
    assert words in str(info.value)
    assert "t.json" in str(info.value)


def test_json_syntax_errors_show_the_line_and_a_caret() -> None:
    with pytest.raises(InputFormatError) as info:
        Trajectory.loads('{"format": "x",\n "robots": [1 2]}', file="t.json")
    text = str(info.value)
    assert text.startswith("t.json:2:")
    assert ' "robots": [1 2]' in text and "^" in text


def test_nan_is_rejected() -> None:
    text = _doc().replace('"end_time": 2.0', '"end_time": NaN')
    with pytest.raises(InputFormatError):
        Trajectory.loads(text)


def test_position_and_presence() -> None:
    t = Track("a", [1, 3], [[0, 0], [20, 10]], left=5.0)
    assert t.position(0.5) is None
    assert t.position(2) == (10.0, 5.0)
    assert t.position(4) == (20.0, 10.0)
    assert t.position(5) is None
    assert t.entered == 1.0 and t.end == 3.0


def test_arrival_is_the_start_of_the_final_stay_on_the_goal() -> None:
    tr = Track("a", [0, 1, 2, 3], [(5, 0), (0, 0), (5, 0), (5, 0)])
    assert tr.arrival((5.0, 0.0)) == 2.0  # it passed the goal at 0, left, came back at 2
    assert tr.arrival((0.0, 0.0)) is None  # not there at the end
    assert Track("b", [4], [(5, 0)]).arrival((5.0, 0.0)) == 4.0
    assert Track("c", [0, 1], [(5, 0), (5, 0)], left=2.0).arrival((5.0, 0.0)) is None
