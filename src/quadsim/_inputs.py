"""Input files read safely: regular files only, and no more than a limit of bytes.

Scenario TOML files, CSV reference tables and vehicle presets are read through
:func:`read_input_bytes`: a FIFO, a device such as ``/dev/zero``, a socket or a folder is refused
before anything is read (so nothing blocks or fills memory), and so is a file larger than the limit.
This module sits below every layer, so :mod:`quadsim.traj` and :mod:`quadsim.io` share it.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

#: Largest input file read by default [bytes] (CSV reference tables: 1 h of rows at 1 kHz is about 70 MiB).
MAX_FILE_BYTES = 128 * 2**20


def size_text(n: float) -> str:
    """``n`` bytes as ``"1.5 GiB"`` or ``"320 MiB"``."""
    return f"{n / 2**30:.3g} GiB" if n >= 2**30 else f"{n / 2**20:.3g} MiB"


class InputFileError(ValueError):
    """An input file that is refused before it is read: ``str(exc)`` is the reason."""


def read_input_bytes(path: str | Path, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes (else :class:`InputFileError`).

    The file is opened without blocking (a FIFO with no writer would block an ordinary open), its
    type is checked on the open descriptor, and at most ``limit + 1`` bytes are read, so a file
    that grows while it is read is refused too.
    """
    with open_input(path, limit) as f:
        data = f.read(limit + 1)
    if len(data) > limit:
        raise InputFileError(f"larger than {size_text(limit)} (the input file limit)")
    return data


def open_input(path: str | Path, limit: int = MAX_FILE_BYTES):
    """``path`` opened for reading in binary, once it is known to be a regular file of at most ``limit`` bytes.

    Raises :class:`InputFileError` (a folder, FIFO, device or socket, or too large) or ``OSError``
    (missing, no permission).
    """
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise InputFileError(f"not a regular file ({_kind(info.st_mode)})")
        if info.st_size > limit:
            raise InputFileError(f"{size_text(info.st_size)}, larger than {size_text(limit)} (the input file limit)")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a plain file"
