"""Reading TOML data files with errors that name the file and the field; no numerics."""

from __future__ import annotations

import hashlib
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from lct_opt.io.errors import ConfigError


def load_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file, turning syntax errors into a :class:`ConfigError`."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as exc:
        raise ConfigError(p, "<file>", "file not found", "check the path") from exc
    except IsADirectoryError as exc:
        raise ConfigError(p, "<file>", "is a folder, not a TOML file", "give a file") from exc
    except PermissionError as exc:
        raise ConfigError(p, "<file>", "cannot be read (permission denied)", "check it") from exc
    except UnicodeDecodeError as exc:
        raise ConfigError(
            p, "<syntax>", f"not UTF-8 text ({exc.reason} at byte {exc.start})", "save it as UTF-8"
        ) from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(p, "<syntax>", f"not valid TOML ({exc})", "fix the syntax") from exc
    except OSError as exc:
        raise ConfigError(
            p, "<file>", f"cannot be read ({exc.strerror})", "check the path"
        ) from exc


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file's bytes (used for provenance and cache keys)."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


class Fields:
    """Typed access to one table of a TOML file, with errors naming file and field.

    Parameters
    ----------
    data : Mapping
        The table.
    path : Path or None
        The file it came from.
    prefix : str
        Dotted name of the table inside the file ("" for the root).
    """

    def __init__(self, data: Mapping[str, Any], path: Path | None, prefix: str = "") -> None:
        self.data = data
        self.path = path
        self.prefix = prefix
        self._used: set[str] = set()

    def name(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, problem: str, fix: str) -> ConfigError:
        return ConfigError(self.path, self.name(key), problem, fix)

    def table(self, key: str, required: bool = True) -> Fields:
        self._used.add(key)
        if key not in self.data:
            if required:
                raise self.error(key, "missing table", f"add a [{self.name(key)}] table")
            return Fields({}, self.path, self.name(key))
        val = self.data[key]
        if not isinstance(val, Mapping):
            raise self.error(key, f"expected a table, got {type(val).__name__}", "make it a table")
        return Fields(val, self.path, self.name(key))

    def number(
        self,
        key: str,
        default: float | None = None,
        *,
        positive: bool = False,
        nonneg: bool = False,
        unit: str = "",
    ) -> float:
        self._used.add(key)
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing", f"add '{key} = <number>' ({unit or 'no unit'})")
            return float(default)
        val = self.data[key]
        if isinstance(val, bool) or not isinstance(val, int | float):
            raise self.error(key, f"expected a number, got {val!r}", "write a plain number")
        val = float(val)
        if not math.isfinite(val):
            raise self.error(key, f"must be finite, got {val}", "write a finite number")
        if positive and val <= 0:
            raise self.error(key, f"must be > 0, got {val}", f"give a positive value ({unit})")
        if nonneg and val < 0:
            raise self.error(key, f"must be >= 0, got {val}", f"give a non-negative value ({unit})")
        return val

    def integer(self, key: str, default: int | None = None, *, nonneg: bool = True) -> int:
        self._used.add(key)
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing", f"add '{key} = <integer>'")
            return default
        val = self.data[key]
        if isinstance(val, bool) or not isinstance(val, int):
            raise self.error(key, f"expected an integer, got {val!r}", "write a whole number")
        if nonneg and val < 0:
            raise self.error(key, f"must be >= 0, got {val}", "give a non-negative integer")
        return val

    def string(self, key: str, default: str | None = None, choices: tuple[str, ...] = ()) -> str:
        self._used.add(key)
        if key not in self.data:
            if default is None:
                raise self.error(key, "missing", f"add '{key} = \"...\"'")
            return default
        val = self.data[key]
        if not isinstance(val, str):
            raise self.error(key, f"expected a string, got {val!r}", "quote the value")
        if choices and val not in choices:
            raise self.error(key, f"unknown value {val!r}", f"use one of {', '.join(choices)}")
        return val

    def boolean(self, key: str, default: bool) -> bool:
        self._used.add(key)
        if key not in self.data:
            return default
        val = self.data[key]
        if not isinstance(val, bool):
            raise self.error(key, f"expected true or false, got {val!r}", "write true or false")
        return val

    def reject_unknown(self) -> None:
        """Raise on keys that were never read (typos)."""
        for key in self.data:
            if key not in self._used:
                raise self.error(key, "unknown field", "remove it or check its spelling")
