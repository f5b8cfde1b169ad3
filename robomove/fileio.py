"""File input and output: text read with clear errors, output written atomically.

Input is read up to :func:`robomove.limits.max_input_bytes`; a larger file is refused before
it is read. Output goes to a temporary file beside the target, then is renamed into place: an
interrupted or failing write leaves whatever was at the target before untouched. A symbolic
link as the target is followed: the file it points to is replaced, the link stays.

Temporary files are named ``.<target name>.robomove-tmp-<random><suffix>`` (TEMP_MARK). A
write interrupted by an exception or by SIGTERM (the command line turns it into an
exception) removes its temporary file; one killed outright (SIGKILL, a power cut) cannot,
and leaves a file of that name beside the target, safe to delete.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import BinaryIO

from robomove import limits
from robomove.errors import RobomoveError

TEMP_MARK = ".robomove-tmp-"


def decode_text(data: bytes, name: str) -> str:
    """`data` as UTF-8 text; a RobomoveError naming `name` for binary or non-UTF-8 bytes."""
    if b"\0" in data:
        raise RobomoveError(f"{name}: looks like a binary file, not text")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise RobomoveError(
            f"{name}: not UTF-8 text (byte {exc.start} cannot be decoded)"
        ) from None


def _too_big(name: str, limit: int) -> RobomoveError:
    return RobomoveError(
        f"{name}: the file is larger than the input limit of {limit:,} bytes "
        "(set ROBOMOVE_MAX_INPUT_BYTES to raise it)"
    )


def read_limited(stream: BinaryIO, name: str) -> bytes:
    """At most the input limit of bytes from `stream`; a RobomoveError if there are more."""
    limit = limits.max_input_bytes()
    data = stream.read(limit + 1)
    if len(data) > limit:
        raise _too_big(name, limit)
    return data


def read_bytes(path: str | os.PathLike[str]) -> bytes:
    """The bytes of the file at `path`, refusing a file beyond the input limit unread."""
    try:
        with open(path, "rb") as f:
            with contextlib.suppress(OSError):
                limit = limits.max_input_bytes()
                if os.fstat(f.fileno()).st_size > limit:
                    raise _too_big(str(path), limit)
            return read_limited(f, str(path))
    except OSError as exc:
        raise RobomoveError(f"{path}: cannot read: {exc.strerror or exc}") from None


def read_text(path: str | os.PathLike[str]) -> str:
    """The UTF-8 text of the file at `path`; a RobomoveError if it cannot be read as text."""
    return decode_text(read_bytes(path), str(path))


def _real_target(target: str | os.PathLike[str]) -> Path:
    """The file a write to `target` replaces: symbolic links followed; an empty name refused."""
    if not str(target).strip():
        raise RobomoveError("the output file name is empty")
    path = Path(os.path.realpath(target))
    if path.is_dir():
        raise RobomoveError(f"{target}: is a folder, not a file")
    return path


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str], *, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto `target` on success.

    On an exception the temporary file is removed and the target is left as it was.
    """
    real = _real_target(target)
    try:
        fd, name = tempfile.mkstemp(
            prefix=f".{real.name}{TEMP_MARK}", suffix=suffix or ".tmp", dir=real.parent
        )
    except OSError as exc:
        raise RobomoveError(f"{target}: cannot write: {exc.strerror or exc}") from None
    tmp = Path(name)
    try:
        os.close(fd)
        yield tmp
        with contextlib.suppress(OSError):
            mode = real.stat().st_mode & 0o777 if real.exists() else 0o644
            os.chmod(tmp, mode)
        os.replace(tmp, real)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_bytes(target: str | os.PathLike[str], data: bytes) -> None:
    """Write `data` to `target` atomically."""
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(target: str | os.PathLike[str], text: str) -> None:
    """Write `text` (UTF-8) to `target` atomically."""
    atomic_write_bytes(target, text.encode("utf-8"))
