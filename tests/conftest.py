import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
# No network here: never let a hub lookup wait for one.
os.environ.setdefault("HF_HUB_OFFLINE", "1")


@pytest.fixture(scope="session")
def source(tmp_path_factory) -> Path:
    """Three scripted episodes (cubes, set1, cubes; PNG images), shared by the whole run."""
    from de_distill.datasets.collect import CollectConfig, collect

    out = tmp_path_factory.mktemp("faults") / "expert"
    return collect(CollectConfig(out=str(out), sets=("cubes", "set1"), episodes=3,
                                 use_videos=False), progress=False)


@pytest.fixture(scope="session")
def views(source) -> Path:
    """``source`` rendered into the executor's views (sim backend, mask+edge)."""
    from de_distill.datasets.render import RenderConfig, render_dataset

    return render_dataset(RenderConfig(input=str(source), out=str(source.parent / "views")),
                          progress=False)
