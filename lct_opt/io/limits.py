"""Resource limits: memory estimates checked before anything is allocated, and the delay bound.

Owns the limits a run must stay within (memory, measurement-delay length) and the estimates
that are compared with them, so a run that could not finish is refused at once with a clear
message instead of taking the machine's memory. Must not allocate or simulate.
"""

from __future__ import annotations

import os

from lct_opt.io.errors import ResourceLimitError

MEMORY_ENV = "LCT_OPT_MAX_MEMORY"
"""Environment variable: the memory limit, GiB (``lct-opt --max-memory`` sets it)."""

DELAY_ENV = "LCT_OPT_MAX_DELAY"
"""Environment variable: the longest measurement delay allowed, controller periods."""

DEFAULT_MAX_DELAY = 100
"""Default delay bound, controller periods (0.1 s at 1 kHz). Each period of delay adds three
states to the compiled loop, so the generated code grows with it."""

BYTES_PER_RUN_STEP = 192
"""Peak memory of one simulated run per time step, bytes: about 20 doubles (the raw outputs,
their traces and the stacked result, the wind torque and its filter states), measured with
``/usr/bin/time`` on ``lct-opt simulate --runs 100`` and ``--runs 400`` (3.2 MB per 20 000-step
run), with a margin of 20 %."""

GIB = 1024**3


def physical_memory() -> int:
    """This machine's physical memory, bytes (0 when unknown)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - platform dependent
        return 0


def _env_number(name: str) -> float | None:
    text = os.environ.get(name)
    if not text:
        return None
    try:
        val = float(text)
    except ValueError:
        raise ResourceLimitError(
            f"${name} = {text!r} is not a number. Fix: give a positive number or unset it"
        ) from None
    if not val > 0 or val == float("inf"):
        raise ResourceLimitError(f"${name} = {text!r} must be a positive, finite number")
    return val


def memory_limit() -> int:
    """The memory a run may use, bytes: ``$LCT_OPT_MAX_MEMORY`` GiB, else half the machine's
    physical memory (8 GiB when unknown)."""
    gib = _env_number(MEMORY_ENV)
    if gib is not None:
        return int(gib * GIB)
    phys = physical_memory()
    return phys // 2 if phys > 0 else 8 * GIB


def max_delay() -> int:
    """The longest measurement delay allowed, controller periods (``$LCT_OPT_MAX_DELAY``)."""
    val = _env_number(DELAY_ENV)
    return DEFAULT_MAX_DELAY if val is None else int(val)


def check_memory(need: float, what: str, fix: str) -> None:
    """Refuse work whose estimated memory ``need`` (bytes) is above :func:`memory_limit`.

    Raises
    ------
    ResourceLimitError
        Naming what was estimated, the estimate, the limit and the fix.
    """
    limit = memory_limit()
    if need > limit:
        raise ResourceLimitError(
            f"{what} would need about {need / GIB:.3g} GiB, above the limit of "
            f"{limit / GIB:.3g} GiB. Fix: {fix}, or raise the limit with --max-memory GIB "
            f"(or ${MEMORY_ENV})"
        )


def run_batch_bytes(n_runs: int, n_steps: int) -> float:
    """Estimated peak memory of simulating ``n_runs`` runs of ``n_steps`` steps, bytes."""
    return float(n_runs) * float(n_steps) * BYTES_PER_RUN_STEP


def check_run_batch(n_runs: int, n_steps: int, what: str = "the runs") -> None:
    """Refuse a batch of runs (runs x horizon) that would not fit in memory."""
    check_memory(
        run_batch_bytes(n_runs, n_steps),
        f"{what} ({n_runs} run(s) x {n_steps} steps)",
        "use fewer runs or seeds, or a shorter simulation.horizon",
    )


def check_delay(delay: int, where: str = "--delay") -> None:
    """Refuse a measurement delay above :func:`max_delay` (controller periods)."""
    limit = max_delay()
    if delay > limit:
        raise ResourceLimitError(
            f"{where}: a delay of {delay} controller periods is above the limit of {limit} "
            f"(each period adds three states to the compiled loop). Fix: give a delay <= "
            f"{limit}, or raise the limit with ${DELAY_ENV}"
        )
