"""``de-distill publish``: validate a dataset, write its card, push it to the Hugging Face hub."""

from __future__ import annotations

import os
from pathlib import Path

from de_distill.datasets.features import ACTION, camera_names
from de_distill.datasets.reading import open_dataset
from de_distill.datasets.recording import read_metadata


class PublishError(RuntimeError):
    """Publishing failed; nothing was changed."""


def validate(root: Path):
    """Load the dataset with LeRobot and check what a user of it needs; return it."""
    ds = open_dataset(root)
    problems = []
    if ds.num_episodes < 1:
        problems.append("it has no episodes")
    if not camera_names(ds.meta.features):
        problems.append("it has no camera features (observation.images.*)")
    if ACTION not in ds.meta.features:
        problems.append(f"it has no '{ACTION}' feature")
    missing_stats = [k for k in (ACTION, *(f for f in ds.meta.features if f.startswith(
        "observation."))) if k not in (ds.meta.stats or {})]
    if missing_stats:
        problems.append(f"meta/stats.json lacks {', '.join(missing_stats)}")
    if problems:
        raise ValueError(f"{root} cannot be published: {'; '.join(problems)}")
    return ds


def describe(root: Path, ds, repo_id: str) -> str:
    """The card's description: provenance, success, representation, how to load it."""
    meta = read_metadata(root)
    episodes = meta.get("episodes", [])
    source = meta.get("source") or meta
    lines = ["Recorded with de-distill in a MuJoCo simulation of the RGB-stacking benchmark.",
             ""]
    if source.get("teacher"):
        lines.append(f"- **Teacher:** `{source['teacher']}`")
    if source.get("sets"):
        lines.append(f"- **Object sets:** {', '.join(source['sets'])}")
    if source.get("task"):
        lines.append(f"- **Task:** {source['task']}")
    if episodes:
        rate = sum(bool(e.get("success")) for e in episodes) / len(episodes)
        lines.append(f"- **Episodes:** {len(episodes)}, success rate {rate:.1%}")
    lines.append(f"- **Frames:** {ds.meta.total_frames} at {ds.meta.fps} fps")
    if meta.get("representation"):
        lines.append(f"- **Executor views:** `{meta['representation']}` from the "
                     f"`{meta['backend']}` dispatcher backend (channels: top-object mask, "
                     "bottom-object mask, edges)")
    lines += ["", "Load it with LeRobot:", "", "```python",
              "from lerobot.datasets.lerobot_dataset import LeRobotDataset",
              f'dataset = LeRobotDataset("{repo_id}")', "```"]
    return "\n".join(lines)


def _token() -> str | None:
    from huggingface_hub import get_token

    return os.environ.get("HF_TOKEN") or get_token()


def publish(root: Path, repo_id: str, *, dry_run: bool = False, private: bool = False) -> str:
    """Validate, write ``README.md`` (the dataset card) into the dataset and upload it; return
    the card. A ``dry_run`` validates and builds the card but writes and uploads nothing."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from de_distill.datasets.lerobot_internals import create_lerobot_dataset_card

    root = Path(root)
    if "/" not in repo_id or repo_id.count("/") != 1:
        raise ValueError(f"--repo-id {repo_id!r} must look like USER/NAME")
    ds = validate(root)
    description = describe(root, ds, repo_id)
    token = None
    if not dry_run:
        token = _token()
        if not token:
            raise PublishError("no Hugging Face token: run `hf auth login` or set HF_TOKEN")
        try:
            from huggingface_hub import HfApi

            HfApi(token=token).whoami()
        except Exception as exc:
            text = f"{type(exc).__name__}: {exc}".replace(token, "***")
            raise PublishError(f"cannot reach the Hugging Face hub ({text.splitlines()[0]}); "
                               "check the network and token") from None
    card = create_lerobot_dataset_card(tags=["de-distill", "rgb-stacking"],
                                       dataset_info=ds.meta.info, license="apache-2.0",
                                       repo_id=repo_id, dataset_description=description)
    if dry_run:
        return str(card)
    tmp = root / "README.md.partial"
    tmp.write_text(str(card))
    tmp.replace(root / "README.md")
    try:
        LeRobotDataset(repo_id, root=root).push_to_hub(
            tags=["de-distill"], private=private, dataset_description=description)
    except Exception as exc:
        text = f"{type(exc).__name__}: {exc}".replace(token, "***")
        raise PublishError(f"upload to {repo_id} failed: {text.splitlines()[0]}") from None
    return str(card)
