"""Render a report page headless to a PNG and check that none of its images is broken.

Usage::

    python scripts/screenshot_report.py results/sweeps/default            # report.html
    python scripts/screenshot_report.py results/index.html /tmp/index.png --height 6000
    python scripts/screenshot_report.py results                           # index.html

A folder stands for its ``report.html`` (a sweep) or else its ``index.html`` (the results
folder's entry page). Two checks, and the script exits with status 1 when either fails:

* every ``<img>`` source is a PNG data URI that decodes, or a relative link to a file that
  exists (read from the page's own markup);
* the browser loaded every image: a copy of the page with a few lines of script, put beside
  it for the run and removed afterwards, records the images whose ``naturalWidth`` is 0 after
  the load event, and Chromium's ``--dump-dom`` reports them.

Needs Chromium (Debian: ``apt-get install chromium``); without it the script does the first
check only, says so, and exits with that check's status. The browser runs with a fresh
temporary profile, no network services and no sandbox (for containers), and is stopped after
``--timeout`` seconds.
"""

from __future__ import annotations

import argparse
import base64
import binascii
import json
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import unquote, urlparse

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
"""Executable names tried, in order."""

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--hide-scrollbars",
)
"""Chromium flags of every run: headless, no sandbox, no network services."""

PROBE = """<script>
window.addEventListener("load", function () {
  var bad = [];
  for (var i = 0; i < document.images.length; i++) {
    var im = document.images[i];
    if (!im.complete || im.naturalWidth === 0) bad.push(im.getAttribute("src").slice(0, 120));
  }
  document.body.setAttribute("data-images", String(document.images.length));
  document.body.setAttribute("data-broken", JSON.stringify(bad));
});
</script>"""
"""Put before ``</body>`` of the probe copy: marks the body with the broken images."""

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def find_browser() -> str | None:
    """Path of a Chromium-family browser, or None."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def screenshot_command(
    browser: str, page: Path, png: Path, profile: Path, width: int, height: int
) -> list[str]:
    """The headless Chromium command line that writes ``png`` from ``page``."""
    return [
        browser,
        *FLAGS,
        f"--user-data-dir={profile}",
        f"--screenshot={png}",
        f"--window-size={width},{height}",
        page.resolve().as_uri(),
    ]


def dump_command(browser: str, page: Path, profile: Path) -> list[str]:
    """The headless Chromium command line that prints ``page``'s DOM after it has loaded."""
    return [
        browser,
        *FLAGS,
        f"--user-data-dir={profile}",
        "--virtual-time-budget=15000",
        "--dump-dom",
        page.resolve().as_uri(),
    ]


class _Images(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.sources: list[str] = []

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        if tag == "img":
            self.sources.append(dict(attrs).get("src") or "")


def image_sources(page: Path) -> list[str]:
    """The ``src`` of every ``<img>`` of the page, in order."""
    parser = _Images()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser.sources


def static_problems(page: Path) -> list[str]:
    """Images of the page that can not load: a data URI that is not a PNG, a remote link, or
    a relative link to a missing file."""
    bad = []
    for src in image_sources(page):
        if src.startswith("data:"):
            head, _, data = src.partition(",")
            try:
                ok = head.endswith(";base64") and base64.b64decode(data)[:8] == PNG_MAGIC
            except (binascii.Error, ValueError):
                ok = False
            if not ok:
                bad.append(f"data URI that is not a PNG: {src[:60]}")
            continue
        url = urlparse(src)
        if url.scheme or url.netloc or not url.path:
            bad.append(f"not a relative link: {src}")
        elif not (page.parent / unquote(url.path)).is_file():
            bad.append(f"missing file: {src}")
    return bad


def browser_problems(browser: str, page: Path, timeout: float) -> tuple[int, list[str]]:
    """(images the browser saw, those it could not load), from a probe copy beside the page."""
    text = page.read_text(encoding="utf-8")
    probe = page.with_name(f".probe-{uuid.uuid4().hex}.html")
    probe.write_text(text.replace("</body>", PROBE + "</body>", 1), encoding="utf-8")
    try:
        with tempfile.TemporaryDirectory(prefix="lct_chromium_") as profile:
            proc = subprocess.run(
                dump_command(browser, probe, Path(profile)),
                capture_output=True,
                text=True,
                timeout=timeout,
            )
    finally:
        probe.unlink(missing_ok=True)
    n = re.search(r'data-images="(\d+)"', proc.stdout)
    m = re.search(r'data-broken="([^"]*)"', proc.stdout)
    if n is None or m is None:
        return 0, [f"the probe did not run (status {proc.returncode}): {proc.stderr[-500:]}"]
    return int(n.group(1)), json.loads(m.group(1).replace("&quot;", '"'))


def _page(arg: str) -> Path:
    p = Path(arg)
    if p.is_dir():
        p = p / "report.html" if (p / "report.html").is_file() else p / "index.html"
    return p


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", help="an HTML page, or a folder holding report.html or index.html")
    ap.add_argument("png", nargs="?", default=None, help="output PNG (default: beside the page)")
    ap.add_argument("--width", type=int, default=1400, help="window width, px")
    ap.add_argument("--height", type=int, default=3000, help="window height, px")
    ap.add_argument("--timeout", type=float, default=120.0, help="give up after this, s")
    args = ap.parse_args(argv)
    page = _page(args.page)
    if not page.is_file():
        print(f"screenshot_report: no page {page}", file=sys.stderr)
        return 2
    problems = static_problems(page)
    n_img = len(image_sources(page))
    png = Path(args.png) if args.png else page.with_suffix(".png")
    browser = find_browser()
    if browser is None:
        print(
            "screenshot_report: no Chromium found (tried "
            f"{', '.join(BROWSERS)}; install it with `apt-get install chromium`): checked the "
            "markup only",
            file=sys.stderr,
        )
    else:
        try:
            seen, broken = browser_problems(browser, page, args.timeout)
            problems += [f"the browser could not load: {b}" for b in broken]
            if seen != n_img:
                problems.append(f"the browser saw {seen} images, the markup has {n_img}")
            with tempfile.TemporaryDirectory(prefix="lct_chromium_") as profile:
                cmd = screenshot_command(
                    browser, page, png.resolve(), Path(profile), args.width, args.height
                )
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
        except subprocess.TimeoutExpired:
            print(f"screenshot_report: {browser} took over {args.timeout:g} s", file=sys.stderr)
            return 1
        if proc.returncode != 0 or not png.exists():
            print(f"screenshot_report: {browser} failed:\n{proc.stderr[-2000:]}", file=sys.stderr)
            return 1
        print(png)
    for p in problems:
        print(f"screenshot_report: broken image: {p}", file=sys.stderr)
    print(f"screenshot_report: {n_img} images, {len(problems)} broken", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
