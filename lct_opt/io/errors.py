"""Typed exceptions for user errors; owns no numerics and never prints."""

from __future__ import annotations

from pathlib import Path


class LctOptError(Exception):
    """Base class of every error the toolbox raises on purpose."""


class ConfigError(LctOptError, ValueError):
    """A data file (model, scenario, spec, gain set, wind record) is malformed.

    The message names the file, the field and what to do about it.

    Parameters
    ----------
    path : str or Path or None
        The offending file, or None for in-memory input.
    field : str
        Dotted name of the offending field, e.g. ``"wind.mean_speed"``.
    problem : str
        What is wrong.
    fix : str
        What the user should do.
    """

    def __init__(self, path: str | Path | None, field: str, problem: str, fix: str) -> None:
        self.path = None if path is None else Path(path)
        self.field = field
        self.problem = problem
        self.fix = fix
        where = f"{self.path}" if self.path is not None else "<input>"
        super().__init__(f"{where}: field '{field}': {problem}. Fix: {fix}")


class SynthesisError(LctOptError):
    """A controller synthesis failed; the message names the failed condition."""


class SimulationError(LctOptError):
    """A simulation could not be set up (not raised for divergence, which is a result)."""
