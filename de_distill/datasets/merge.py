"""Several datasets as one (e.g. the teacher's views and episodes that start at a program's
switch point): LeRobot's own merge, our sidecar metadata joined, the result checked and
only then moved into place."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

from de_distill.datasets.features import IMAGE_PREFIX, METADATA_FILE
from de_distill.datasets.reading import open_dataset
from de_distill.datasets.recording import partial_path, read_metadata
from de_distill.locking import writes_output

MATCHING = {"representation": "rgb", "backend": None, "edges": None}
"""What every merged dataset must have been rendered with (a student sees one kind of view),
and what a dataset that records none of it holds (an RGB recording)."""


@dataclass
class MergeConfig:
    """What to merge into what."""

    inputs: tuple[str, ...]
    """Datasets to merge, in order; the first one's task is the merged dataset's task."""
    out: str
    """Output dataset directory (must not exist)."""
    drop: tuple[str, ...] = ()
    """Features left out of the merged dataset, e.g. ``observation.physics``, whose size
    differs between scene conditions (a student trains without it)."""


def _check_features(datasets: list, roots: list[Path], drop: tuple[str, ...]) -> None:
    """A one-line error for the first feature that differs from the first dataset's (LeRobot
    prints both feature tables whole), naming ``--drop`` where leaving it out is the fix."""
    first = datasets[0].meta.features
    for name in drop:
        if all(name not in ds.meta.features for ds in datasets):
            raise ValueError(f"--drop {name}: no input has it (features: {', '.join(first)})")
    for root, ds in zip(roots[1:], datasets[1:], strict=True):
        features = ds.meta.features
        for name in sorted((set(first) | set(features)) - set(drop)):
            a, b = first.get(name), features.get(name)
            if _kind(a) != _kind(b):
                fix = ("render them at one size (render --image-size)"
                       if name.startswith(IMAGE_PREFIX) and a and b else
                       f"leave it out with --drop {name}")
                raise ValueError(f"cannot merge {root}: its {name} is {_kind(b)}, "
                                 f"{_kind(a)} in {roots[0]}; {fix}")


def _kind(feature: dict | None) -> str:
    """A feature's dtype and shape as the merge error names them."""
    return "missing" if feature is None else f"{feature['dtype']} {tuple(feature['shape'])}"


def _joined_metadata(roots: list[Path]) -> dict:
    """The first dataset's metadata, every dataset's episodes (each naming its source) and
    the union of their object sets."""
    metas = [read_metadata(root) for root in roots]
    for key, default in MATCHING.items():
        values = [m.get(key, default) for m in metas]
        if len({json.dumps(v) for v in values}) > 1:
            made = ", ".join(f"{root} {v!r}" for root, v in zip(roots, values, strict=True))
            raise ValueError(f"cannot merge datasets of different {key}s ({made}); render "
                             "them alike first")
    sources = [m.get("source") or m for m in metas]
    sets = list(dict.fromkeys(s for src in sources for s in src.get("sets", [])))
    merged = {k: v for k, v in metas[0].items() if k != "episodes"}
    if "source" in merged:
        merged["source"] = merged["source"] | {"sets": sets}
    else:
        merged["sets"] = sets
    merged["merged_from"] = [str(root.resolve()) for root in roots]
    merged["episodes"] = [dict(episode, merged_from=str(root.resolve()))
                          for root, m in zip(roots, metas, strict=True)
                          for episode in m.get("episodes", [])]
    return merged


@writes_output("merge", lambda cfg, *_, **__: cfg.out)
def merge(cfg: MergeConfig) -> Path:
    """Merge ``cfg.inputs`` into a new dataset at ``cfg.out``."""
    from lerobot.datasets.dataset_tools import merge_datasets, modify_features

    from de_distill.datasets.verify import verify_dataset

    roots, out = [Path(p) for p in cfg.inputs], Path(cfg.out)
    if len(roots) < 2:
        raise ValueError("merge needs at least two datasets: de-distill merge A B --out OUT")
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new --out (a merge never overwrites)")
    datasets = [open_dataset(root) for root in roots]
    info = _joined_metadata(roots)
    _check_features(datasets, roots, cfg.drop)
    lengths = [int(ds.meta.episodes[i]["length"]) for ds in datasets
               for i in range(ds.meta.total_episodes)]
    partial = partial_path(out)
    copies = partial.with_name(partial.name + "-inputs")  # the inputs without --drop's features
    for path in (partial, copies):
        shutil.rmtree(path, ignore_errors=True)
    for i, ds in enumerate(datasets):
        dropped = [name for name in cfg.drop if name in ds.meta.features]
        if dropped:
            datasets[i] = modify_features(ds, remove_features=dropped, output_dir=copies / str(i),
                                          repo_id=f"local/{out.name}-{i}")
    merge_datasets(datasets, output_repo_id=f"local/{out.name}", output_dir=partial)
    shutil.rmtree(copies, ignore_errors=True)
    (partial / METADATA_FILE).write_text(json.dumps(info, indent=1))
    verify_dataset(partial, lengths)
    partial.replace(out)
    return out
