"""The command line under hostile use: signals, odd options, symlinks, a fake scheduler."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from robomove.cli import main
from robomove.errors import RobomoveError
from robomove.fileio import TEMP_MARK, atomic_path, atomic_write_text

ROOT = Path(__file__).resolve().parent.parent
CROWDED = ROOT / "scenarios" / "crowded.rmv"


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "--seed", "-1"], "--seed: expected an integer seed from 0"),
        (["run", "--seed", "9" * 5000], "--seed: expected an integer seed"),
        (["run", "--gif", "x.gif", "--fps", "1e-9"], "--fps: expected a number of frames"),
        (["run", "--gif", "x.gif", "--scale", "1e9"], "--scale: expected a scale from 0.01"),
        (["run", "-t", "nan"], "--time-limit: expected a positive number"),
        (["run", "--trajectory", ""], "expected a file or folder name"),
        (["bench", "-t", "inf"], "--time-limit: expected a number of seconds"),
        (["bench", "--workers", "0"], "--workers: expected an integer count from 1"),
        (["report", "scenarios/paper.rmv", "-o", ""], "expected a file or folder name"),
        (["play", "--speed", "1e300"], "--speed: expected a playback speed"),
        (["import", "x.map", "--agents", "-3"], "--agents: expected an integer count"),
    ],
)
def test_an_option_out_of_range_is_a_usage_error(
    capsys: pytest.CaptureFixture[str], argv: list[str], words: str
) -> None:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert words in err and "Traceback" not in err


def test_fmt_write_on_a_symlink_formats_the_real_file(tmp_path: Path) -> None:
    real = tmp_path / "real.rmv"
    real.write_text("workspace   400 x 400\n")
    link = tmp_path / "link.rmv"
    link.symlink_to(real)
    assert main(["fmt", "--write", str(link)]) == 0
    assert link.is_symlink() and real.read_text() == "workspace 400 x 400\n"


def test_an_empty_output_name_is_refused() -> None:
    with pytest.raises(RobomoveError, match="empty"):
        atomic_write_text("", "x")


def test_an_interrupted_write_leaves_no_temporary_file(tmp_path: Path) -> None:
    target = tmp_path / "out.json"
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        assert TEMP_MARK in tmp.name and tmp.name.startswith(".out.json")
        tmp.write_text("half")
        raise KeyboardInterrupt
    assert list(tmp_path.iterdir()) == []


def _run_and_signal(sig: int, after: float, *extra: str) -> subprocess.CompletedProcess[bytes]:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen(
        [sys.executable, "-m", "robomove", "run", str(CROWDED), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    time.sleep(after)
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    return subprocess.CompletedProcess(p.args, p.returncode, out, err)


@pytest.mark.slow
@pytest.mark.parametrize("after", [0.25, 0.5, 1.0])
def test_ctrl_c_at_any_moment_exits_130_without_a_traceback(after: float) -> None:
    # from 0.25 s on robomove's code runs (the imports of the sub-commands take the first
    # second); a signal in Python's own start-up, before any of it, is Python's
    done = _run_and_signal(signal.SIGINT, after)
    # 0: the run finished first; -2: Python re-raised SIGINT on its way out (an interrupt
    # inside an import can leave that flag set): the shell sees 130 either way
    assert done.returncode in (130, -signal.SIGINT, 0), done.stderr
    assert b"Traceback" not in done.stderr


@pytest.mark.slow
def test_sigterm_exits_143_cleanly_and_removes_temporary_files(tmp_path: Path) -> None:
    out = tmp_path / "t.json"
    # a forced refinement keeps the run busy well past the signal
    done = _run_and_signal(signal.SIGTERM, 1.0, "--refine", "20", "--trajectory", str(out))
    assert done.returncode in (143, 0), done.stderr
    assert b"Traceback" not in done.stderr
    assert not [p for p in tmp_path.iterdir() if TEMP_MARK in p.name]


@pytest.mark.slow
def test_an_address_that_is_not_a_dask_scheduler_is_a_one_line_error() -> None:
    pytest.importorskip("dask.distributed")
    from robomove.benchmark.sweep import dask_executor

    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    accepted: list[socket.socket] = []
    threading.Thread(target=lambda: accepted.append(server.accept()[0]), daemon=True).start()
    port = server.getsockname()[1]
    try:
        with (
            pytest.raises(RobomoveError) as info,
            dask_executor(f"tcp://127.0.0.1:{port}", connect_timeout=1.0),
        ):
            pass
    finally:
        server.close()
    assert "cannot reach the Dask scheduler" in str(info.value)
    assert "\n" not in str(info.value)
