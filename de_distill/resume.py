"""Resuming a run that has already finished: with the same settings it reports itself
complete and exits 0 (as ``make`` does); with other settings it is refused, naming them."""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any


def _as_json(value: Any) -> Any:
    return json.loads(json.dumps(value, default=str))


def differences(saved: Mapping[str, Any], mine: Mapping[str, Any],
                ignore: Iterable[str] = ()) -> list[str]:
    """``name saved (now mine)`` for every setting of ``mine`` that ``saved`` records otherwise
    (a setting ``saved`` lacks came after the run was made: it counts as the same)."""
    skip = set(ignore) | {key for key in mine if key not in saved}  # newer than the run
    return [f"{key} {_as_json(saved[key])!r} (now {_as_json(value)!r})"
            for key, value in mine.items()
            if key not in skip and _as_json(saved[key]) != _as_json(value)]


def report_complete(out: str | Path, saved: Mapping[str, Any], mine: Mapping[str, Any],
                    summary: str, ignore: Iterable[str] = ()) -> None:
    """Print that ``out`` is complete, or raise ValueError if it was made with other settings."""
    diff = differences(saved, mine, ignore)
    if diff:
        raise ValueError(f"--resume: {out} was finished with other settings: {', '.join(diff)}; "
                         "use the same flags, or a new --out")
    print(f"{out} is complete ({summary}): nothing to do")


def report_run_complete(run: Path, config_file: str, cfg: Any, done: str) -> None:
    """:func:`report_complete` for a training run that saved its dataclass config as
    ``run/config_file``; ``done`` says how far it got (e.g. "3000 steps")."""
    from dataclasses import asdict

    report_complete(run, json.loads((run / config_file).read_text()), asdict(cfg),
                    f"{done}, best policy in {run / 'best'}", ignore=("resume", "threads"))

