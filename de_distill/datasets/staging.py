"""Crash-safe staging of recorded episodes: one compressed file per episode, written atomically.

Collection writes every finished episode here first; the LeRobot dataset is built from the
staged episodes. A kill at any moment loses at most the episode in flight, and a resumed run
rebuilds the dataset from what is staged.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np


@dataclass
class EpisodeMeta:
    """What we record about an episode beyond its frames."""

    attempt: int
    """Attempt index; episode seeds are ``seed + attempt``."""
    seed: int
    object_set: str
    objects: dict[str, str]
    """Object id per prop name, e.g. ``{"red": "r3", ...}``."""
    task: str
    teacher: str
    success: bool
    length: int


def write_npz(path: Path, arrays: dict[str, np.ndarray], compress: bool = True) -> None:
    """Write ``arrays`` to ``path`` atomically: beside it, synced, then renamed."""
    tmp = path.with_name(path.name + ".partial")
    with open(tmp, "wb") as f:
        (np.savez_compressed if compress else np.savez)(f, **arrays)
        f.flush()
        os.fsync(f.fileno())
    tmp.replace(path)


class Staging:
    """A directory of staged episodes ``attempt_XXXXXX.npz`` (+ ``.json`` metadata)."""

    def __init__(self, root: Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    def _path(self, attempt: int, suffix: str) -> Path:
        return self.root / f"attempt_{attempt:06d}{suffix}"

    def write(self, meta: EpisodeMeta, frames: dict[str, np.ndarray] | None,
              compress: bool = True) -> None:
        """Stage one attempt; ``frames`` None records a discarded attempt (metadata only).

        ``compress=False`` trades disk for the CPU time of the process that stages.
        """
        if frames is not None:
            write_npz(self._path(meta.attempt, ".npz"), frames, compress)
        tmp = self._path(meta.attempt, ".json.partial")
        tmp.write_text(json.dumps(asdict(meta) | {"kept": frames is not None}))
        tmp.replace(self._path(meta.attempt, ".json"))  # the json marks the attempt as done

    def done(self) -> dict[int, dict]:
        """Metadata of every finished attempt (``kept`` tells whether it has frames)."""
        out = {}
        for p in sorted(self.root.glob("attempt_*.json")):
            meta = json.loads(p.read_text())
            if meta["kept"] and not self._path(meta["attempt"], ".npz").exists():
                continue  # frames lost: redo the attempt
            out[meta["attempt"]] = meta
        return out

    def frames(self, attempt: int) -> dict[str, np.ndarray]:
        with np.load(self._path(attempt, ".npz")) as data:
            return {k: data[k] for k in data.files}
