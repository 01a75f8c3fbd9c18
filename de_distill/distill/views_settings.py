"""The dispatcher settings a student inherits from its training data: what ``de-distill
render`` recorded beside a dataset (representation, backend, edge method, task), so that
the student is later run behind the dispatcher that made its views."""

from __future__ import annotations

from pathlib import Path

from de_distill.datasets.recording import read_metadata
from de_distill.distill.configuration_executor import ExecutorConfig
from de_distill.sim.tasks import parse_task


def views_settings(root: str | Path, arch: str, flag: str) -> dict:
    """The ``ExecutorConfig`` fields set by dataset ``root`` for a student of ``arch``
    (``executor``: dispatcher views, ``monolithic``: raw RGB; a foreign dataset is RGB).
    Refuses, naming ``flag``, a dataset of the other kind."""
    meta = read_metadata(Path(root))
    source = meta.get("source") or meta
    representation = meta.get("representation", "rgb")
    if (arch == "executor") == (representation == "rgb"):
        needs = "dispatcher views (de-distill render)" if arch == "executor" else "raw RGB"
        raise ValueError(f"{flag} needs {needs}; {root} holds {representation!r} images")
    settings = {"trained_task": parse_task(source.get("task", "stack red on blue")).text}
    if arch == "executor":
        settings |= {"representation": representation, "backend": meta.get("backend", "sim"),
                     "edge_method": meta.get("edges", "canny")}
    return settings


def adopt_views(config: ExecutorConfig, root: str | Path) -> None:
    """Set ``config`` from dataset ``root``'s recorded settings (``lerobot-train`` builds a
    student from a dataset this way); a field set on the command line to another value than
    the dataset's is refused in one line."""
    from de_distill.distill.configuration_monolithic import MonolithicConfig

    arch = "monolithic" if isinstance(config, MonolithicConfig) else "executor"
    defaults = type(config)()
    for key, value in views_settings(root, arch, f"--policy.type={config.type}").items():
        mine = getattr(config, key)
        if mine != getattr(defaults, key) and mine != value:
            raise ValueError(f"--policy.{key}={mine} contradicts {root}, whose views were "
                             f"made with {key}={value}: drop the flag or render the dataset "
                             "again")
        setattr(config, key, value)
