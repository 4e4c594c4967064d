"""Fuzz profiles and the count of cases per loader.

``LCT_OPT_FUZZ=deep`` runs the deep profile (many more examples per loader); the default
``ci`` profile is derandomized, so CI sees the same cases on every run, and keeps the whole
suite within a minute. No example database is written (the work tree stays clean).
"""

from __future__ import annotations

import os
from collections import Counter

from hypothesis import HealthCheck, settings
from mutate import COUNTS

PROFILES = {"ci": 150, "deep": 3000}
"""Examples per fuzz test in each profile."""

settings.register_profile(
    "ci",
    max_examples=PROFILES["ci"],
    derandomize=True,
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
settings.register_profile(
    "deep",
    max_examples=PROFILES["deep"],
    deadline=None,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)
PROFILE = os.environ.get("LCT_OPT_FUZZ", "ci")
settings.load_profile(PROFILE if PROFILE in PROFILES else "ci")


def pytest_terminal_summary(terminalreporter) -> None:
    if not COUNTS:
        return
    tr = terminalreporter
    tr.section(f"fuzz cases per loader (profile {PROFILE})")
    tr.write_line(
        f"{'loader':24s} {'cases':>7s} {'accepted':>9s} {'refused':>8s} "
        f"{'tracebacks':>10s} {'non-finite accepted':>20s}"
    )
    total = Counter()
    for name in sorted(COUNTS):
        c = COUNTS[name]
        total.update(c)
        tr.write_line(
            f"{name:24s} {c['cases']:7d} {c['accepted']:9d} {c['refused']:8d} "
            f"{c['traceback']:10d} {c['nonfinite']:20d}"
        )
    tr.write_line(
        f"{'total':24s} {total['cases']:7d} {total['accepted']:9d} "
        f"{total['refused']:8d} {total['traceback']:10d} {total['nonfinite']:20d}"
    )
