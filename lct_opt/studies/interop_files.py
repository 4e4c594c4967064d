"""What the MATLAB and FMU exports share: safe names for C and XML, and atomic binary writes.

Owns the restriction of every name that reaches generated C, XML or a MATLAB file to a safe
set, and the atomic write of a binary output. Must not know what the exported files contain.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from lct_opt.io.errors import LctOptError

IDENTIFIER = re.compile(r"[A-Za-z][A-Za-z0-9_]{0,62}")
"""A model identifier: a C identifier (and a MATLAB name) of at most 63 characters that
starts with a letter."""

_UNSAFE = re.compile(r"[^A-Za-z0-9_.+-]")


def check_identifier(name: str, what: str = "model identifier") -> str:
    """``name`` when it is an :data:`IDENTIFIER`.

    Raises
    ------
    LctOptError
        Naming the rule, when it is not (a usage error).
    """
    if not IDENTIFIER.fullmatch(name):
        raise LctOptError(
            f"the {what} {name!r} is not allowed: use a letter followed by up to 62 letters, "
            "digits or underscores (it names C symbols and files)"
        )
    return name


def safe_label(text: str, limit: int = 80) -> str:
    """``text`` with every character outside ``[A-Za-z0-9_.+-]`` replaced by ``_``.

    Labels (a gain set's stem, a controller name) go into C comments, XML attributes and
    MATLAB strings; this set cannot end a comment, open markup or carry a path.
    """
    return _UNSAFE.sub("_", text)[:limit] or "_"


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` so readers see the old file or the new one, never half."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; outputs are meant to be read by others
        os.replace(tmp, p)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return p


def check_suffix(path: str | Path, suffix: str) -> Path:
    """``path`` as a Path when it ends in ``suffix``.

    Raises
    ------
    LctOptError
        When it does not, or when it names an existing folder (a usage error).
    """
    p = Path(path)
    if p.suffix.lower() != suffix:
        raise LctOptError(f"--out {p.name!r} must name a {suffix} file (end it in {suffix})")
    if p.is_dir():
        raise LctOptError(f"--out {p.name!r} is a folder: give a {suffix} file name")
    return p
