"""The linear feedback controller as one type: its matrices, its file, its discretisation.

Owns :class:`StateSpaceController` (e = r - theta_A in deg to u_c in V, continuous time),
the controller file format every synthesis route writes, and :class:`DiscreteController`,
its sampled form for the loop. Must not synthesise (that is :mod:`lct_opt.synth`) or build
CasADi expressions (that is :mod:`lct_opt.controllers.statespace`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import control
import numpy as np

from lct_opt.io.atomic import atomic_write_text, nonfinite_path
from lct_opt.io.errors import ConfigError
from lct_opt.model.plant import zoh

CONTROLLER_SCHEMA = 1
"""Version of the controller file (``lct-opt synth`` writes it; the default ships in the
package)."""

DISCRETIZATIONS = ("tustin", "zoh")
"""How a continuous controller is sampled for the loop."""

_FIX = "write it with `lct-opt synth --out F` (HinfResult.save)"


def _siso(A: Any, B: Any, C: Any, D: Any) -> tuple[np.ndarray, ...]:
    """The four matrices as float arrays of a single-input single-output realisation.

    Raises
    ------
    ValueError
        Naming the matrix whose shape or entries are wrong.
    """
    mats = [np.array(M, dtype=float) for M in (A, B, C, D)]
    A_, B_, C_, D_ = (np.atleast_2d(M) if M.size else M.reshape(0, 0) for M in mats)
    n = A_.shape[0] if A_.size else 0
    A_ = A_.reshape(n, n)
    B_ = B_.reshape(n, 1) if n else np.zeros((0, 1))
    C_ = C_.reshape(1, n) if n else np.zeros((1, 0))
    D_ = D_.reshape(1, 1)
    for name, M in zip("ABCD", (A_, B_, C_, D_), strict=True):
        if not np.all(np.isfinite(M)):
            raise ValueError(f"{name}: has non-finite entries")
        M.setflags(write=False)
    return A_, B_, C_, D_


@dataclass(frozen=True, eq=False)
class StateSpaceController:
    r"""A continuous linear feedback controller :math:`u_c = K(s)\, e`.

    .. math::

        \dot x_K = A x_K + B e, \qquad u_c = C x_K + D e,

    with e = r - theta_A in deg and u_c in V (the unit of the existing P gain, V/deg).

    Attributes
    ----------
    A, B, C, D : ndarray
        (n, n), (n, 1), (1, n), (1, 1); read-only.
    source : str
        Where it came from: a file (as outputs name it) or a synthesis.
    metadata : Mapping
        Everything a controller file carries besides the matrices (gamma, margins, weights,
        ``designed_for`` with the plant's hash, ...).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    source: str = ""
    metadata: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        try:
            A, B, C, D = _siso(self.A, self.B, self.C, self.D)
        except ValueError as exc:
            raise ValueError(f"controller matrices: {exc}") from exc
        for name, M in zip("ABCD", (A, B, C, D), strict=True):
            object.__setattr__(self, name, M)

    @property
    def order(self) -> int:
        """Number of states."""
        return int(self.A.shape[0])

    @property
    def ss(self) -> control.StateSpace:
        """The controller as ``control.StateSpace`` (input "e" in deg, output "u_c" in V)."""
        return control.ss(self.A, self.B, self.C, self.D, inputs=["e"], outputs=["u_c"], name="K")

    @property
    def designed_for(self) -> Mapping[str, Any]:
        """What the controller was designed for (``plant_hash``, ``model_file``), or empty."""
        d = self.metadata.get("designed_for")
        return d if isinstance(d, Mapping) else {}

    def gain(self, omega: float) -> float:
        """|K(j omega)|, V/deg, at ``omega`` rad/s."""
        n = self.order
        H = self.C @ np.linalg.solve(1j * omega * np.eye(n) - self.A, self.B) + self.D
        return float(abs(H[0, 0]))

    def discretize(self, dt: float, method: str = "tustin") -> DiscreteController:
        """The controller sampled at step ``dt`` (s).

        See :meth:`DiscreteController.from_continuous` for ``method``.
        """
        return DiscreteController.from_continuous(self.A, self.B, self.C, self.D, dt, method)

    def to_dict(self) -> dict[str, Any]:
        """The controller file as a JSON-able dictionary (matrices first, then metadata)."""
        out: dict[str, Any] = {
            "schema": CONTROLLER_SCHEMA,
            "kind": "hinf_controller",
            "time": "continuous",
            "input": {"name": "e", "unit": "deg", "definition": "r - theta_A"},
            "output": {"name": "u_c", "unit": "V"},
        }
        out.update(self.metadata)
        out.update({k: getattr(self, k).tolist() for k in "ABCD"})
        return out

    def to_json(self) -> str:
        """The controller file's text: sorted keys, strict JSON (no NaN or Infinity)."""
        return json.dumps(self.to_dict(), indent=2, sort_keys=True, allow_nan=False)

    def save(self, path: str | Path) -> Path:
        """Write the controller file atomically."""
        return atomic_write_text(Path(path), self.to_json() + "\n")

    @classmethod
    def from_dict(cls, data: Any, path: str | Path | None = None) -> StateSpaceController:
        """Read a controller file's dictionary, checking schema, shapes and entries.

        Raises
        ------
        ConfigError
            Naming the file and the field when the document is malformed.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(path, "<root>", "expected a JSON object", _FIX)
        if data.get("schema") != CONTROLLER_SCHEMA:
            raise ConfigError(
                path,
                "schema",
                f"unsupported schema {data.get('schema')!r}",
                f"use schema = {CONTROLLER_SCHEMA}; {_FIX}",
            )
        mats = []
        for key in "ABCD":
            if key not in data:
                raise ConfigError(path, key, "missing", f"add the {key} matrix as a list of rows")
            try:
                M = np.array(data[key], dtype=float)
            except (TypeError, ValueError) as exc:
                raise ConfigError(
                    path, key, "not a numeric matrix", "write a list of rows"
                ) from exc
            if M.ndim > 2:
                raise ConfigError(
                    path, key, f"expected a 2-D matrix, got {M.ndim}-D", "a list of rows"
                )
            mats.append(M)
        A = mats[0]
        if A.ndim == 2 and A.shape[0] != A.shape[1]:
            raise ConfigError(path, "A", f"shape {A.shape} is not square", "give an n x n matrix")
        n = int(round(math.sqrt(A.size)))
        sizes = {"A": n * n, "B": n, "C": n, "D": 1}
        for key, M in zip("ABCD", mats, strict=True):
            if M.size != sizes[key]:
                raise ConfigError(
                    path,
                    key,
                    f"has {M.size} entries; a {n}-state single-input single-output "
                    f"controller needs {sizes[key]}",
                    "make the shapes agree",
                )
            if not np.all(np.isfinite(M)):
                raise ConfigError(path, key, "has NaN or infinite entries", "write finite numbers")
        meta = {k: v for k, v in data.items() if k not in ("A", "B", "C", "D")}
        bad = nonfinite_path(meta)
        if bad is not None:
            raise ConfigError(path, bad, "is not a finite number", "write a finite number or null")
        src = "" if path is None else str(path)
        A, B, C, D = mats
        return cls(A, B, C, D, source=src, metadata=meta)


def load_controller(path: str | Path) -> StateSpaceController:
    """Read a controller file.

    Raises
    ------
    ConfigError
        Naming the file and the field when the file is missing or malformed.
    """
    from lct_opt.io.resources import display_path

    p = Path(path)
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError as exc:
        raise ConfigError(p, "<file>", "file not found", "check the path") from exc
    except IsADirectoryError as exc:
        raise ConfigError(
            p, "<file>", "is a folder, not a controller file", "give a .json file"
        ) from exc
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(p, "<syntax>", f"not valid JSON ({exc})", _FIX) from exc
    except OSError as exc:
        raise ConfigError(
            p, "<file>", f"cannot be read ({exc.strerror})", "check the path"
        ) from exc
    K = StateSpaceController.from_dict(data, p)
    return StateSpaceController(K.A, K.B, K.C, K.D, display_path(p) or "", K.metadata)


@dataclass(frozen=True)
class DiscreteController:
    """A discrete linear feedback controller, input e in deg, output u in V.

    Attributes
    ----------
    A, B, C, D : ndarray
        (nk, nk), (nk, 1), (1, nk), (1, 1).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def order(self) -> int:
        return self.A.shape[0]

    @classmethod
    def from_continuous(
        cls,
        A: np.ndarray,
        B: np.ndarray,
        C: np.ndarray,
        D: np.ndarray,
        dt: float,
        method: str = "tustin",
    ) -> DiscreteController:
        """Discretise a continuous controller at step ``dt`` (s).

        Parameters
        ----------
        method : {"tustin", "zoh"}
            ``"tustin"`` (bilinear; the default for controller emulation: it keeps the
            frequency response up to Nyquist, where the paper's H-inf controller has gains
            above 1e4 V/deg) or ``"zoh"`` (step-invariant).
        """
        if not (dt > 0 and math.isfinite(dt)):
            raise ValueError(f"controller step must be a finite number > 0 s, got {dt}")
        A = np.atleast_2d(A)
        B = np.atleast_2d(B).reshape(-1, 1)
        C = np.atleast_2d(C).reshape(1, -1)
        D = np.atleast_2d(D).reshape(1, 1)
        if method == "zoh":
            Ad, Bd = zoh(A, B, dt)
            return cls(Ad, Bd, C, D)
        if method != "tustin":
            raise ValueError(f"method must be one of {DISCRETIZATIONS}, got {method!r}")
        n = A.shape[0]
        M = np.eye(n) - 0.5 * dt * A
        Ad = np.linalg.solve(M, np.eye(n) + 0.5 * dt * A)
        Bd = np.linalg.solve(M, B) * dt
        # Output map of the bilinear transform with state x_k (input held over the step).
        Cd = C @ np.linalg.solve(M, np.eye(n))
        Dd = D + 0.5 * dt * (C @ np.linalg.solve(M, B))
        return cls(Ad, Bd, Cd, Dd)
