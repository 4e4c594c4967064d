"""Progress bars (tqdm) on stderr; the only place the toolbox draws progress."""

from __future__ import annotations

from tqdm.auto import tqdm


def progress_bar(total: int, desc: str, unit: str = "it", disable: bool = False) -> tqdm:
    """A tqdm bar on stderr, off when ``disable`` or when stderr is not a terminal in CI."""
    return tqdm(total=total, desc=desc, unit=unit, disable=disable, leave=False, dynamic_ncols=True)
