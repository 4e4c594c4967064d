"""Optimiser checkpoints for resuming a tuning run.

Owns the checkpoint file. Must not optimise.
"""

from __future__ import annotations

import pickle
from pathlib import Path


class Checkpoint:
    """Resumable optimiser state in one file, written atomically after every generation.

    The file is a local cache of this machine's run (it holds the pickled CMA-ES state and
    NumPy's generator state), keyed by the hash of everything that defines the run.
    """

    def __init__(self, path: Path | None, key: str) -> None:
        self.path = path
        self.key = key

    def load(self) -> dict | None:
        if self.path is None or not self.path.exists():
            return None
        with self.path.open("rb") as fh:
            state = pickle.load(fh)
        return state if state.get("key") == self.key else None

    def save(self, state: dict) -> None:
        if self.path is None:
            return
        state = {**state, "key": self.key}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".tmp")
        with tmp.open("wb") as fh:
            pickle.dump(state, fh)
        tmp.replace(self.path)

    def clear(self) -> None:
        if self.path is not None and self.path.exists():
            self.path.unlink()
