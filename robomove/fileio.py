"""File input and output: text read with clear errors, output written atomically.

Output goes to a temporary file beside the target, then is renamed into place: an
interrupted or failing write leaves whatever was at the target before untouched.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from robomove.errors import RobomoveError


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


def read_text(path: str | os.PathLike[str]) -> str:
    """The UTF-8 text of the file at `path`; a RobomoveError if it cannot be read as text."""
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise RobomoveError(f"{path}: cannot read: {exc.strerror}") from None
    return decode_text(data, str(path))


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str], *, suffix: str = "") -> Iterator[Path]:
    """Yield a temporary path in the target's folder; rename it onto `target` on success.

    On an exception the temporary file is removed and the target is left as it was.
    """
    target = Path(target)
    folder = target.parent if str(target.parent) else Path(".")
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix or ".tmp", dir=folder)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with contextlib.suppress(OSError):
            mode = target.stat().st_mode & 0o777 if target.exists() else 0o644
            os.chmod(tmp, mode)
        os.replace(tmp, target)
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
