"""Run seeds as text: ``100-163`` (inclusive range), ``100,105,110`` (list) or ``7``.

One grammar serves the command line and the provenance written into files, so a seed set
printed by one command can be pasted into another.
"""

from __future__ import annotations

from collections.abc import Sequence


def parse_seeds(text: str) -> tuple[int, ...]:
    """Parse a seed set; raise ValueError naming the grammar when ``text`` does not follow it.

    Ranges are inclusive; seeds are integers >= 0 and may not repeat.
    """
    seeds: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                a, b = (int(x) for x in part.split("-", 1))
                if b < a:
                    raise ValueError(part)
                seeds += list(range(a, b + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise ValueError(
            f"expected seeds as a range 100-163, a list 100,101 or one seed, got {text!r}"
        ) from None
    if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds) or not seeds:
        raise ValueError(f"seeds must be distinct integers >= 0, got {text!r}")
    return tuple(seeds)


def seed_text(seeds: Sequence[int]) -> str:
    """The shortest text :func:`parse_seeds` reads back as ``seeds`` (runs become ranges)."""
    parts: list[str] = []
    i = 0
    s = list(seeds)
    while i < len(s):
        j = i
        while j + 1 < len(s) and s[j + 1] == s[j] + 1:
            j += 1
        parts.append(str(s[i]) if j == i else f"{s[i]}-{s[j]}")
        i = j + 1
    return ",".join(parts)
