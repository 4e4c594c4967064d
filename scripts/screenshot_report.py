"""Render a sweep report page headless to a PNG, to look at it as a reader would.

Usage::

    python scripts/screenshot_report.py results/sweeps/default            # -> report.png
    python scripts/screenshot_report.py results/sweeps/default/report.html out.png --height 4000

Needs Chromium (Debian: ``apt-get install chromium``); without it the script says so and
exits with status 0 (nothing to check). The browser runs with a fresh temporary profile, no
network services and no sandbox (for containers), and is stopped after ``--timeout`` seconds.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
"""Executable names tried, in order."""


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
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--hide-scrollbars",
        f"--user-data-dir={profile}",
        f"--screenshot={png}",
        f"--window-size={width},{height}",
        page.resolve().as_uri(),
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", help="report.html, or the sweep folder holding it")
    ap.add_argument("png", nargs="?", default=None, help="output PNG (default: beside the page)")
    ap.add_argument("--width", type=int, default=1400, help="window width, px")
    ap.add_argument("--height", type=int, default=3000, help="window height, px")
    ap.add_argument("--timeout", type=float, default=120.0, help="give up after this, s")
    args = ap.parse_args(argv)
    page = Path(args.page)
    if page.is_dir():
        page = page / "report.html"
    if not page.is_file():
        print(f"screenshot_report: no page {page}", file=sys.stderr)
        return 2
    png = Path(args.png) if args.png else page.with_suffix(".png")
    browser = find_browser()
    if browser is None:
        print(
            "screenshot_report: skipped: no Chromium found (tried "
            f"{', '.join(BROWSERS)}); install it with `apt-get install chromium`",
            file=sys.stderr,
        )
        return 0
    with tempfile.TemporaryDirectory(prefix="lct_chromium_") as profile:
        cmd = screenshot_command(
            browser, page, png.resolve(), Path(profile), args.width, args.height
        )
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=args.timeout)
        except subprocess.TimeoutExpired:
            print(f"screenshot_report: {browser} took over {args.timeout:g} s", file=sys.stderr)
            return 1
    if proc.returncode != 0 or not png.exists():
        print(f"screenshot_report: {browser} failed:\n{proc.stderr[-2000:]}", file=sys.stderr)
        return 1
    print(png)
    return 0


if __name__ == "__main__":
    sys.exit(main())
