"""Self-contained HTML and Markdown pieces: the style sheet, inline images, tables, CSV.

Owns the markup every report page shares. Must not compute numbers.
"""

from __future__ import annotations

import base64
import csv
import html
import io
from pathlib import Path

from lct_opt.io.atomic import atomic_write_text

# ------------------------------------------------------------------------- writing


_CSS = """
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


def _img(path: Path, alt: str) -> str:
    data = base64.b64encode(path.read_bytes()).decode("ascii")
    return f'<img alt="{html.escape(alt)}" src="data:image/png;base64,{data}">'


def _table_html(head: list[str], rows: list[list[tuple[str, str]]], left: int = 1) -> str:
    """rows: cells as (text, css class)."""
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


def _table_md(head: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _write_csv(path: Path, rows: list[dict]) -> Path:
    buf = io.StringIO()
    if rows:
        w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return atomic_write_text(path, buf.getvalue())
