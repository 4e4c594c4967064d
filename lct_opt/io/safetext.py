"""Text from files and the command line, made safe where it lands: names, paths, C, Markdown.

Owns the one safe set of names that become file names, the confinement of writes to an
output folder, and the escaping of user text (paths, names) pasted into generated C,
FMU model descriptions and Markdown tables. Must not write any file.
"""

from __future__ import annotations

import re
from pathlib import Path

from lct_opt.io.errors import ConfigError

NAME_RE = re.compile(r"[A-Za-z0-9][A-Za-z0-9._+-]{0,63}")
"""A safe name: 1 to 64 characters of letters, digits, ``.``, ``_``, ``+`` and ``-``, not
starting with a dot or a dash (so never ``..``, a hidden file or an option)."""

NAME_FIX = (
    "use 1 to 64 letters, digits, '.', '_', '+' or '-', starting with a letter or digit "
    "(no '/', no '..')"
)


def is_safe_name(name: object) -> bool:
    """Whether ``name`` is in the safe set of :data:`NAME_RE`."""
    return isinstance(name, str) and NAME_RE.fullmatch(name) is not None and ".." not in name


def check_name(name: object, path: str | Path | None, field: str) -> str:
    """``name`` if it is safe as a file name, else a :class:`ConfigError` naming ``field``."""
    if not is_safe_name(name):
        raise ConfigError(path, field, f"{name!r} is not a safe name", NAME_FIX)
    return str(name)


def confined(out: str | Path, *parts: str) -> Path:
    """``out/parts...``, checked to stay inside ``out`` once resolved (links included).

    Raises
    ------
    ConfigError
        When the resolved path leaves ``out`` (a ``..`` or a link out of the folder).
    """
    root = Path(out)
    target = root.joinpath(*parts)
    base = root.resolve()
    try:
        target.resolve().relative_to(base)
    except ValueError:
        raise ConfigError(
            str(target),
            "<output>",
            f"the file would be written outside the output folder {root}",
            "use a plain file name without '..' or links that leave --out",
        ) from None
    return target


_CONTROL = re.compile(r"[\x00-\x1f\x7f\u2028\u2029\x85]")


def one_line(text: object, limit: int = 200) -> str:
    """``text`` on one printable line: control characters (newlines included) become ``?``
    and the text is cut to ``limit`` characters."""
    s = _CONTROL.sub("?", str(text))
    return s if len(s) <= limit else s[: limit - 3] + "..."


def c_comment(text: object, limit: int = 200) -> str:
    """``text`` safe inside a C block comment: one line, no ``*/``, no trigraph (every ``?``
    becomes ``_``), no line continuation, printable ASCII only."""
    s = one_line(text, limit)
    s = "".join(ch if 32 <= ord(ch) < 127 else "_" for ch in s).replace("?", "_")
    return s.replace("*/", "*_/").replace("/*", "/_*").replace("\\", "/")


def c_identifier(text: str) -> str:
    """``text`` as a C identifier (letters, digits and ``_``, not starting with a digit)."""
    s = re.sub(r"[^A-Za-z0-9_]", "_", text) or "_"
    return "_" + s if s[0].isdigit() else s


def xml_attr(text: object, limit: int = 200) -> str:
    """``text`` safe inside a double-quoted XML attribute (one line, entities escaped)."""
    s = one_line(text, limit)
    return (
        s.replace("&", "&amp;")
        .replace("<", "&lt;")
        .replace(">", "&gt;")
        .replace('"', "&quot;")
        .replace("'", "&apos;")
    )


def markdown_cell(text: object, limit: int = 200) -> str:
    """``text`` safe in one Markdown table cell: one line, ``|`` and markup escaped."""
    s = one_line(text, limit)
    for ch in "\\|`*_[]<>#":
        s = s.replace(ch, "\\" + ch)
    return s
