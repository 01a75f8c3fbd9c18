import os
from collections.abc import Callable
from pathlib import Path

import pytest
from filelock import FileLock

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
# No network here: never let a hub lookup wait for one.
os.environ.setdefault("HF_HUB_OFFLINE", "1")
# Under pytest-xdist each worker has a core of its own: torch threads would only contend.
if os.environ.get("PYTEST_XDIST_WORKER"):
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def _built_once(tmp_path_factory, name: str, build: Callable[[Path], object]) -> Path:
    """``build(path)`` once per test run: pytest-xdist's workers share one base directory,
    and whichever comes first builds while the others wait on the lock."""
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent
    path, done = root / name, root / f"{name}.done"
    with FileLock(root / f"{name}.fixture-lock"):  # not {name}.lock: the outputs lock
        if not done.exists():
            build(path)
            done.touch()
    return path


@pytest.fixture(scope="session")
def source(tmp_path_factory) -> Path:
    """Three scripted episodes (cubes, set1, cubes; PNG images), shared by the whole run."""
    from de_distill.datasets.collect import CollectConfig, collect

    return _built_once(tmp_path_factory, "expert", lambda out: collect(
        CollectConfig(out=str(out), sets=("cubes", "set1"), episodes=3, use_videos=False),
        progress=False))


@pytest.fixture(scope="session")
def views(source, tmp_path_factory) -> Path:
    """``source`` rendered into the executor's views (sim backend, mask+edge)."""
    from de_distill.datasets.render import RenderConfig, render_dataset

    return _built_once(tmp_path_factory, "views", lambda out: render_dataset(
        RenderConfig(input=str(source), out=str(out)), progress=False))


@pytest.fixture(scope="session")
def act_dir(tmp_path_factory):
    """A tiny ACT policy trained for a few steps with LeRobot's own API, then saved."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from de_distill.datasets.collect import CollectConfig, collect

    root = tmp_path_factory.mktemp("act")
    data = collect(CollectConfig(out=str(root / "data"), episodes=1), progress=False)
    meta = LeRobotDataset("local/data", root=data, video_backend="pyav").meta
    cfg = ACTConfig(chunk_size=4, n_action_steps=4, dim_model=32, n_heads=2, dim_feedforward=64,
                    n_encoder_layers=1, n_decoder_layers=1, use_vae=False,
                    pretrained_backbone_weights=None, device="cpu")
    policy = make_policy(cfg, ds_meta=meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    ds = LeRobotDataset("local/data", root=data, video_backend="pyav",
                        delta_timestamps={"action": [i / 20 for i in range(4)]})
    optimizer = torch.optim.Adam(policy.parameters(), 1e-3)
    losses = []
    for i, batch in enumerate(torch.utils.data.DataLoader(ds, batch_size=8, shuffle=True)):
        loss, _ = policy.forward(pre(batch))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(float(loss))
        if i == 5:
            break
    out = root / "policy"
    for part in (policy, pre, post):
        part.save_pretrained(out)
    return out
