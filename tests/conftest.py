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
    from de_distill.datasets.collect import CollectConfig, collect
    from tests.tiny_act import train_tiny_act

    root = tmp_path_factory.mktemp("act")
    data = collect(CollectConfig(out=str(root / "data"), episodes=1), progress=False)
    return train_tiny_act(data, root / "policy")
