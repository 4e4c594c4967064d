"""An advisory lock on an output folder, so two runs never write into one ``--out`` at once.

Owns the lock file ``<out>/.lct-opt.lock`` (``fcntl.flock``, released by the kernel when the
process ends, however it ends). Must not know what the folder holds.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from lct_opt.io.errors import OutputBusyError

LOCK_NAME = ".lct-opt.lock"
"""The lock file inside a locked output folder."""


@contextlib.contextmanager
def locked_output(out: str | Path, wait: bool = False) -> Iterator[Path]:
    """Hold the lock on output folder ``out`` (created if missing) for the ``with`` block.

    Parameters
    ----------
    out : str or Path
        The output folder.
    wait : bool
        Wait for another holder to finish instead of refusing.

    Raises
    ------
    OutputBusyError
        When another process holds the lock and ``wait`` is False; the message names the
        holder's process id and the fix.
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    lock = folder / LOCK_NAME
    fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            raise OutputBusyError(
                f"{folder}: another lct-opt run (process {holder}) is writing into this "
                "folder. Fix: wait for it to finish, pass --wait to queue behind it, or give "
                "another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield folder
    finally:
        os.close(fd)  # closing the descriptor releases the lock
