"""User-private folders and files that may run code here: the compile cache's rules of trust.

Owns the checks that a folder is this user's alone (mode 0700, owned by the user, as ssh
checks its keys), that a file in it is not writable by anyone else, the SHA-256 record kept
beside each file and checked before the file is used, a per-entry lock for builders, and the
cleaning of temporary folders that a killed build left behind. Must not build or load
anything.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import os
import shutil
import stat
import time
from collections.abc import Iterator
from pathlib import Path

from lct_opt.io.errors import UntrustedFileError

HASH_SUFFIX = ".sha256"
"""The record of a file's SHA-256, beside it: ``<file>.sha256`` holding the hex digest."""

BUILD_PREFIX = ".build-"
"""Name prefix of temporary build folders (``.build-<pid>-<random>``)."""

STALE_AFTER_S = 3600.0
"""A temporary build folder older than this (s), or whose process is gone, is stale."""


def _uid() -> int:
    return os.getuid()


def _describe(st: os.stat_result) -> str:
    return f"owner uid {st.st_uid}, mode {stat.S_IMODE(st.st_mode):04o}"


def private_dir(path: str | Path) -> Path:
    """The folder ``path``, created 0700 if missing and checked to be this user's alone.

    An existing folder owned by the user and not writable by group or others is tightened
    to 0700; one owned by someone else, writable by group or others, or a symbolic link, is
    refused.

    Raises
    ------
    UntrustedFileError
        Naming the folder, what is wrong and the fix.
    """
    p = Path(path)
    if not p.exists() and not p.is_symlink():
        p.mkdir(mode=0o700, parents=True, exist_ok=True)
    st = os.lstat(p)
    fix = (
        f"use a folder of your own: 'chmod 700 {p}' if it is yours, or set LCT_OPT_CACHE "
        "to a new folder"
    )
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISDIR(st.st_mode):
        raise UntrustedFileError(f"{p}: the cache is not a plain folder. Fix: {fix}")
    if st.st_uid != _uid():
        raise UntrustedFileError(
            f"{p}: the cache folder is not yours ({_describe(st)}); a library in it could "
            f"run someone else's code in this process. Fix: {fix}"
        )
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise UntrustedFileError(
            f"{p}: the cache folder is writable by group or others ({_describe(st)}), so "
            f"anyone could plant a library in it. Fix: {fix}"
        )
    if stat.S_IMODE(st.st_mode) != 0o700:
        os.chmod(p, 0o700)
    return p


def check_private_file(path: str | Path) -> None:
    """Refuse a file that is a link, not this user's, or writable by group or others.

    Raises
    ------
    UntrustedFileError
    """
    p = Path(path)
    st = os.lstat(p)
    if stat.S_ISLNK(st.st_mode) or not stat.S_ISREG(st.st_mode):
        raise UntrustedFileError(
            f"{p}: not a plain file. Fix: delete it (it is rebuilt on the next run)"
        )
    if st.st_uid != _uid() or st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        raise UntrustedFileError(
            f"{p}: refused to load it ({_describe(st)}): it must be yours and writable by "
            "you alone. Fix: delete it (it is rebuilt on the next run) and check who can "
            "write into the cache"
        )


def sha256_of(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def hash_record(path: str | Path) -> Path:
    """Where the SHA-256 of ``path`` is recorded."""
    p = Path(path)
    return p.with_name(p.name + HASH_SUFFIX)


def record_hash(path: str | Path) -> str:
    """Record the SHA-256 of ``path`` beside it (0600, written atomically); returns it."""
    digest = sha256_of(path)
    rec = hash_record(path)
    tmp = rec.with_name(f"{rec.name}.{os.getpid()}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(digest + "\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, rec)
    return digest


def has_hash_record(path: str | Path) -> bool:
    """Whether ``path`` has a SHA-256 record beside it."""
    return hash_record(path).exists()


def verify(path: str | Path) -> None:
    """Check ``path`` and its record: private, and the bytes match the recorded SHA-256.

    Raises
    ------
    UntrustedFileError
        For a file or record that is not private, a missing record, or a mismatch.
    """
    p = Path(path)
    rec = hash_record(p)
    check_private_file(p)
    if not rec.exists():
        raise UntrustedFileError(
            f"{p}: no recorded SHA-256 beside it ({rec.name}). Fix: delete the file (it is "
            "rebuilt on the next run)"
        )
    check_private_file(rec)
    want = rec.read_text(encoding="ascii", errors="replace").strip()
    got = sha256_of(p)
    if got != want:
        raise UntrustedFileError(
            f"{p}: its SHA-256 {got[:16]}... is not the one recorded when it was built "
            f"({want[:16]}...): the file was changed. Fix: delete it and its {rec.name} (it is "
            "rebuilt on the next run), and check who can write into the cache"
        )


@contextlib.contextmanager
def entry_lock(path: str | Path) -> Iterator[None]:
    """Hold an exclusive lock for building the cache entry ``path`` (``<path>.lock``)."""
    lock = Path(path).with_name(Path(path).name + ".lock")
    fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o600)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def build_dir_name() -> str:
    """The prefix of a new temporary build folder (pass it to ``tempfile.mkdtemp``)."""
    return f"{BUILD_PREFIX}{os.getpid()}-"


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stale_builds(folder: str | Path, now: float | None = None) -> list[Path]:
    """Remove the temporary build folders in ``folder`` that a killed build left behind.

    A folder ``.build-<pid>-*`` is stale when its process is gone or it is older than
    :data:`STALE_AFTER_S`; a ``tmp*`` folder holding ``lct_gen.c`` (older versions) when it
    is older than that. Returns the folders removed.
    """
    base = Path(folder)
    t = time.time() if now is None else now
    removed = []
    for d in base.glob(f"{BUILD_PREFIX}*"):
        try:
            st = os.lstat(d)
        except FileNotFoundError:
            continue
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != _uid():
            continue
        pid_text = d.name[len(BUILD_PREFIX) :].split("-", 1)[0]
        gone = not pid_text.isdigit() or not _alive(int(pid_text))
        if gone or t - st.st_mtime > STALE_AFTER_S:
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
    for d in base.glob("tmp*"):  # build folders of older versions, which had no pid in them
        with contextlib.suppress(OSError):
            st = os.lstat(d)
            legacy = stat.S_ISDIR(st.st_mode) and (d / "lct_gen.c").exists()
            if legacy and st.st_uid == _uid() and t - st.st_mtime > STALE_AFTER_S:
                shutil.rmtree(d, ignore_errors=True)
                removed.append(d)
    return removed
