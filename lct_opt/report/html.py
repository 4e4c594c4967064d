"""Self-contained HTML and Markdown pieces: the style sheet, inline images, tables, CSV.

Owns the markup every report page shares (a page is a sum of :class:`Fragment`). Must not
compute numbers.
"""

from __future__ import annotations

import base64
import csv
import html
import io
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from lct_opt.io.atomic import atomic_write_text

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;color:#1d1d1f;
 max-width:1320px;margin:0 auto;padding:18px 26px;line-height:1.45;background:#fff}
h1{font-size:1.55em;margin:0.2em 0}h2{font-size:1.2em;margin-top:1.6em;
 border-bottom:2px solid #e3e3e8;padding-bottom:3px}
.sub{color:#555;margin-top:0}
.headline{background:#f3f6fb;border-left:5px solid #2c6fbb;padding:10px 18px;margin:14px 0}
.headline li{margin:4px 0}
table{border-collapse:collapse;font-size:0.86em;margin:8px 0 14px}
th,td{border:1px solid #d5d5dc;padding:3px 7px;text-align:right;white-space:nowrap}
th{background:#f0f0f4;white-space:normal;max-width:12em;vertical-align:bottom}
td.w{white-space:normal;text-align:left;max-width:30em}td.l,th.l{text-align:left}
td.ok{color:#0b5d1e;font-weight:600;background:#eaf6ec}
td.div{color:#555;background:repeating-linear-gradient(45deg,#e4e4e4 0 4px,#f7f7f7 4px 8px)}
img{max-width:100%;height:auto;display:block;margin:6px 0}
.scroll{overflow-x:auto}
.note{color:#555;font-size:0.88em}
code{background:#f3f3f5;padding:0 3px}
dl.prov{display:grid;grid-template-columns:max-content 1fr;gap:3px 14px;font-size:0.86em}
dl.prov dt{font-weight:600}dl.prov dd{margin:0;word-break:break-all}
"""
"""The style sheet of every self-contained page."""

Cell = tuple[str, str]
"""A table cell: (text, CSS class), the class "" for none, "ok" (meets), "div" (diverged)."""


# ------------------------------------------------------------------------ fragments


@dataclass(frozen=True)
class Fragment:
    """A piece of a page: HTML elements and Markdown lines, each later joined by newlines.

    Attributes
    ----------
    html : tuple of str
    markdown : tuple of str
    figures : tuple of Path
        Image files the piece shows (embedded in the HTML, linked from the Markdown).
    """

    html: tuple[str, ...] = ()
    markdown: tuple[str, ...] = ()
    figures: tuple[Path, ...] = ()

    def __add__(self, other: Fragment) -> Fragment:
        return Fragment(
            self.html + other.html, self.markdown + other.markdown, self.figures + other.figures
        )

    def __bool__(self) -> bool:
        return bool(self.html or self.markdown)


def join(pieces: Iterable[Fragment]) -> Fragment:
    """The pieces one after the other."""
    out = Fragment()
    for p in pieces:
        out = out + p
    return out


def raw(html_text: str = "", markdown: Sequence[str] = ()) -> Fragment:
    """One HTML element (markup kept as given) and/or Markdown lines."""
    return Fragment((html_text,) if html_text else (), tuple(markdown))


def heading(level: int, text: str) -> Fragment:
    """``<hN>`` and ``#``-heading followed by a blank line."""
    return Fragment(
        (f"<h{level}>{html.escape(text, quote=False)}</h{level}>",), (f"{'#' * level} {text}", "")
    )


def note(html_text: str, markdown: str | None = None) -> Fragment:
    """A small-print paragraph (HTML markup kept); in the Markdown only when given there."""
    md = () if markdown is None else (markdown, "")
    return Fragment((f"<p class='note'>{html_text}</p>",), md)


def figure(path: Path, caption: str, alt: str) -> Fragment:
    """An inline PNG (``caption`` as its alt text) and a Markdown image link (``alt``)."""
    return Fragment((img(path, caption),), (f"![{alt}]({path.name})", ""), (path,))


def table(head: list[str], rows: Sequence[Sequence[Cell]], left: int = 1) -> Fragment:
    """A table in both forms; the HTML keeps the cells' classes, the first ``left`` columns
    left-aligned."""
    md = table_md(head, [[t for t, _ in r] for r in rows])
    return Fragment((table_html(head, rows, left),), (md, ""))


def plain(texts: Iterable[str]) -> list[Cell]:
    """Table cells without a class."""
    return [(t, "") for t in texts]


def bullets(items: Sequence[str]) -> tuple[str, list[str]]:
    """An HTML ``<ul>`` (escaped) and its Markdown list lines."""
    li = "".join(f"<li>{html.escape(s)}</li>" for s in items)
    return f"<ul>{li}</ul>", [f"- {s}" for s in items]


def definitions(items: Sequence[tuple[str, str]]) -> tuple[list[str], list[str]]:
    """``<dt>``/``<dd>`` elements (escaped) and Markdown ``- **term**: text`` lines."""
    return (
        [f"<dt>{html.escape(k)}</dt><dd>{html.escape(v)}</dd>" for k, v in items],
        [f"- **{k}**: {v}" for k, v in items],
    )


# ------------------------------------------------------------------------- documents


def html_document(title: str, body: Sequence[str]) -> str:
    """A self-contained page: ``body`` elements one per line, the style sheet inline."""
    head = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{CSS}</style></head><body>",
    ]
    return "\n".join([*head, *body]) + "</body></html>\n"


def markdown_document(lines: Sequence[str]) -> str:
    return "\n".join(lines) + "\n"


def code_list(names: Iterable[str]) -> str:
    """``<code>a</code>, <code>b</code>`` (escaped)."""
    return ", ".join(f"<code>{html.escape(n)}</code>" for n in names)


# ------------------------------------------------------------------------- elements


def img(path: Path, alt: str) -> str:
    """A PNG file inlined as a data URI."""
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def table_html(head: list[str], rows: Sequence[Sequence[Cell]], left: int = 1) -> str:
    """An HTML table in a horizontally scrolling box; rows are (text, CSS class) cells."""
    h = "".join(
        f'<th class="{"l" if k < left else ""}">{html.escape(t)}</th>' for k, t in enumerate(head)
    )
    body = []
    for r in rows:
        tds = "".join(
            f'<td class="{(cls + (" l" if k < left else "")).strip()}">{html.escape(t)}</td>'
            for k, (t, cls) in enumerate(r)
        )
        body.append(f"<tr>{tds}</tr>")
    return f'<div class="scroll"><table><tr>{h}</tr>{"".join(body)}</table></div>'


def table_md(head: list[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown (pipe) table."""
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def write_csv(path: Path, rows: list[dict]) -> Path:
    """Rows (dicts with the same keys) as CSV, None as an empty field; written atomically."""
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return atomic_write_text(path, buf.getvalue())
