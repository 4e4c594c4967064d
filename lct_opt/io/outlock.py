"""An advisory lock on an output folder, so two runs never write into one ``--out`` at once.

Owns the lock: ``fcntl.flock`` on the folder itself, so no file is added to it, and the kernel
releases it when the process ends, however it ends. Must not know what the folder holds.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from lct_opt.io.errors import OutputBusyError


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
        folder and the fix.
    """
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0) | getattr(os, "O_CLOEXEC", 0))
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            raise OutputBusyError(
                f"{folder}: another lct-opt run is writing into this folder. Fix: wait for "
                "it to finish, pass --wait to queue behind it, or give another --out"
            ) from None
        yield folder
    finally:
        os.close(fd)  # closing the descriptor releases the lock
