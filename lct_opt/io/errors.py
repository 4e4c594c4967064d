"""Typed exceptions for user errors; owns no numerics and never prints."""

from __future__ import annotations

from pathlib import Path


class LctOptError(Exception):
    """Base class of every error the toolbox raises on purpose.

    Attributes
    ----------
    exit_code : int
        The ``lct-opt`` exit status it ends a command with (2: bad input or options).
    """

    exit_code = 2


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


class ResourceLimitError(LctOptError):
    """A run would need more memory (or a longer delay line) than the configured limit.

    Raised before anything is allocated; the message gives the estimate, the limit and how
    to raise it or shrink the run.
    """

    exit_code = 7


class OutputBusyError(LctOptError):
    """Another ``lct-opt`` process holds the lock on the same ``--out`` folder."""

    exit_code = 75


class UntrustedFileError(LctOptError):
    """A file or folder that could run code here (a compiled library, the cache folder) is
    not owned by this user, is writable by others, or does not match its recorded hash."""


class ClusterError(LctOptError):
    """The Dask scheduler named by ``--cluster`` cannot be reached or refuses us."""
