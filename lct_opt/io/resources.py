"""Shipped data and user folders: where the package's own files are, and where caches go.

Owns the lookup of package data (the model, scenarios, tuning specs, weights, gain sets and
the default H-inf controller, all under ``lct_opt/data``) through :mod:`importlib.resources`,
the user cache and configuration folders, and how a path is shown in an output. Must not
parse any file.
"""

from __future__ import annotations

import atexit
import contextlib
import os
from functools import cache
from importlib import resources
from pathlib import Path

import platformdirs

from lct_opt.io.errors import ConfigError

KINDS = {
    "model": ("", ".toml"),
    "scenario": ("scenarios", ".toml"),
    "tuning": ("tuning", ".toml"),
    "controller": ("controllers", ".json"),
    "sweep": ("sweeps", ".toml"),
}
"""Kinds of shipped file: their folder under ``lct_opt/data`` and their suffix."""

SHIPPED_PREFIX = "lct_opt:data/"
"""How a shipped file is named in outputs: ``lct_opt:data/<folder>/<file>``, the same on
every machine."""

_STACK = contextlib.ExitStack()
atexit.register(_STACK.close)


@cache
def data_root() -> Path:
    """The folder of the package data, as a real path (extracted once if zipped)."""
    return Path(_STACK.enter_context(resources.as_file(resources.files("lct_opt") / "data")))


def data_file(kind: str, name: str) -> Path:
    """Path of a shipped file of ``kind`` by its name (without suffix)."""
    folder, suffix = KINDS[kind]
    base = data_root() / folder if folder else data_root()
    return base / f"{name}{suffix}"


def shipped_names(kind: str) -> list[str]:
    """Names (file stems) of the shipped files of ``kind``, sorted."""
    folder, suffix = KINDS[kind]
    base = data_root() / folder if folder else data_root()
    return sorted(p.stem for p in base.glob(f"*{suffix}"))


def is_name(ref: str | Path) -> bool:
    """Whether ``ref`` is a bare name (no folder, no suffix) rather than a path."""
    s = str(ref)
    return not Path(s).suffix and os.sep not in s and "/" not in s


def resolve(ref: str | Path, kind: str, what: str) -> Path:
    """A user's path, or the shipped file of ``kind`` named ``ref``.

    Parameters
    ----------
    ref : str or Path
        A file path, or a bare name such as ``"v15-a6"`` or ``"dob_cpc_p"``.
    kind : str
        One of :data:`KINDS`.
    what : str
        What the file is, for the error message (``"scenario"``, ``"tuning spec"``).

    Raises
    ------
    ConfigError
        For a bare name that no shipped file has; the message lists the known names.
    """
    if not is_name(ref):
        return Path(ref)
    from lct_opt.io.safetext import is_safe_name

    p = data_file(kind, str(ref))
    if not is_safe_name(str(ref)) or not p.exists():
        known = ", ".join(shipped_names(kind)) or "none"
        raise ConfigError(
            str(ref),
            "<file>",
            f"no {what} named {str(ref)!r} is shipped",
            f"give a file path or use one of: {known}",
        )
    return p


def kind_of(path: str | Path) -> str:
    """``"file"``, ``"dir"`` or ``"missing"`` for a path a user gave.

    Raises
    ------
    ConfigError
        When the path cannot even be looked at (a name too long, a permission denied).
    """
    p = Path(path)
    try:
        return "dir" if p.is_dir() else "file" if p.is_file() else "missing"
    except OSError as exc:
        raise ConfigError(
            p, "<file>", f"cannot be read ({exc.strerror})", "check the path"
        ) from exc


def display_path(path: str | Path | None) -> str | None:
    """How a file is named in outputs: never an absolute path of this machine.

    Shipped files read ``lct_opt:data/...``; files under the working directory are relative
    to it; any other file is named by its file name alone.
    """
    if path is None:
        return None
    p = Path(path)
    try:
        return SHIPPED_PREFIX + p.resolve().relative_to(data_root().resolve()).as_posix()
    except ValueError:
        pass
    if not p.is_absolute():
        return p.as_posix()
    try:
        return p.resolve().relative_to(Path.cwd().resolve()).as_posix()
    except ValueError:
        return p.name


def cache_dir() -> Path:
    """The user's cache folder: ``$LCT_OPT_CACHE``, else the platform's (``~/.cache/lct_opt``)."""
    root = os.environ.get("LCT_OPT_CACHE")
    return Path(root) if root else Path(platformdirs.user_cache_dir("lct_opt"))


def config_dir() -> Path:
    """The user's configuration folder: ``$LCT_OPT_CONFIG``, else the platform's
    (``~/.config/lct_opt``)."""
    root = os.environ.get("LCT_OPT_CONFIG")
    return Path(root) if root else Path(platformdirs.user_config_dir("lct_opt"))
