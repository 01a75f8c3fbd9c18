"""Several datasets as one (e.g. the teacher's views and episodes that start at a program's
switch point): LeRobot's own merge, our sidecar metadata joined, the result checked and
only then moved into place."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from pathlib import Path

from de_distill.datasets.features import METADATA_FILE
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
    from lerobot.datasets.dataset_tools import merge_datasets

    from de_distill.datasets.verify import verify_dataset

    roots, out = [Path(p) for p in cfg.inputs], Path(cfg.out)
    if len(roots) < 2:
        raise ValueError("merge needs at least two datasets: de-distill merge A B --out OUT")
    if out.exists():
        raise FileExistsError(f"{out} exists; choose a new --out (a merge never overwrites)")
    datasets = [open_dataset(root) for root in roots]
    info = _joined_metadata(roots)
    partial = partial_path(out)
    shutil.rmtree(partial, ignore_errors=True)
    merge_datasets(datasets, output_repo_id=f"local/{out.name}", output_dir=partial)
    (partial / METADATA_FILE).write_text(json.dumps(info, indent=1))
    lengths = [int(ds.meta.episodes[i]["length"]) for ds in datasets
               for i in range(ds.meta.total_episodes)]
    verify_dataset(partial, lengths)
    partial.replace(out)
    return out
