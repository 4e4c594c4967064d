"""Run a function in a child process with a deadline; owns no numerics and never prints."""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.context
import time
from collections.abc import Callable
from typing import Any

from lct_opt.io.errors import SynthesisError

START_METHODS = ("fork", "spawn", "forkserver")


def run_with_deadline(
    target: Callable[[Any, dict[str, Any]], None],
    payload: dict[str, Any],
    time_limit_s: float,
    start_method: str = "fork",
    what: str = "solver",
) -> dict[str, Any]:
    """Call ``target(conn, payload)`` in a child process and return the dict it sends.

    The child is killed at the deadline, so a hard problem never hangs the caller.

    Parameters
    ----------
    target : callable
        A module-level function ``(conn, payload) -> None`` that sends one dict on ``conn``.
    payload : dict
        Its (picklable) input.
    time_limit_s : float
        Deadline, s.
    start_method : str
        Multiprocessing start method; "fork" is fastest on Linux, "spawn" works everywhere.
    what : str
        Name used in error messages.

    Returns
    -------
    dict
        What the child sent.

    Raises
    ------
    SynthesisError
        On timeout, or when the child dies without an answer.
    """
    if start_method not in mp.get_all_start_methods():
        start_method = "spawn"
    ctx = _context(start_method)
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=target, args=(child, payload), daemon=True)
    t0 = time.perf_counter()
    proc.start()
    child.close()
    try:
        if not parent.poll(time_limit_s):
            raise SynthesisError(
                f"{what} exceeded its time limit of {time_limit_s:g} s and was stopped; the "
                f"problem may be too hard or badly scaled. Try a larger time_limit_s, or a "
                f"larger gamma_start / back-off"
            )
        try:
            out = parent.recv()
        except EOFError as exc:
            raise SynthesisError(
                f"{what} process ended without an answer (exit code {proc.exitcode})"
            ) from exc
    finally:
        if proc.is_alive():
            proc.kill()
        proc.join(timeout=5.0)
        parent.close()
    out.setdefault("wall_time_s", time.perf_counter() - t0)
    return out


def _context(
    start_method: str,
) -> (
    multiprocessing.context.ForkContext
    | multiprocessing.context.SpawnContext
    | multiprocessing.context.ForkServerContext
):
    """The multiprocessing context of a start method this platform has (see START_METHODS)."""
    if start_method == "fork":
        return mp.get_context("fork")
    if start_method == "forkserver":
        return mp.get_context("forkserver")
    return mp.get_context("spawn")
