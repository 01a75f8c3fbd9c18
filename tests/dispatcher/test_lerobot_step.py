import numpy as np
import pytest
import torch
from lerobot.processor import PolicyProcessorPipeline

from de_distill.dispatcher import Dispatcher, make_segmenter
from de_distill.dispatcher.lerobot_step import DispatcherStep
from de_distill.sim import RGBStackingEnv, StackTask

CAMERAS = ("front_left", "back_left")


@pytest.fixture(scope="module")
def frames():
    """Two RGB observations of the benchmark (different seeds), the empty workspace, and the
    same frames as LeRobot hands them to a policy (float (B, 3, H, W) in [0, 1])."""
    env = RGBStackingEnv(cameras=CAMERAS)
    raw = [env.reset(seed=s, options={"task": StackTask("green", "red")})[0] for s in (1, 2)]
    empty = env.scene.render_empty(CAMERAS)
    env.close()
    batch = {f"observation.images.{c}": torch.stack(
        [torch.from_numpy(r[c]).permute(2, 0, 1).float() / 255 for r in raw]) for c in CAMERAS}
    return raw, empty, batch


def _pipeline(step: DispatcherStep) -> PolicyProcessorPipeline:
    return PolicyProcessorPipeline(steps=[step], name="policy_preprocessor")


def _expected(raw, task: str, edge_method: str, empty=None) -> dict[str, np.ndarray]:
    dispatcher = Dispatcher(make_segmenter("color", **({"empty": empty} if empty else {})),
                            "mask+edge", edge_method)
    dispatcher.set_task(task)
    return dispatcher.views({c: raw[c] for c in CAMERAS})


@pytest.mark.parametrize("edge_method", ["canny", "silhouette"])
def test_rgb_frames_become_the_dispatchers_views_for_each_samples_task(frames, edge_method,
                                                                        tmp_path):
    """Per sample, its own task; the same views as the colour-backend dispatcher; and the
    step (its calibration included) survives LeRobot's save/load."""
    raw, empty, batch = frames
    step = DispatcherStep(cameras=list(CAMERAS), edge_method=edge_method)
    if edge_method == "silhouette":
        step.calibrate(empty)
    _pipeline(step).save_pretrained(tmp_path)
    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path,
                                                     config_filename="policy_preprocessor.json")
    tasks = ["stack green on red", "stack blue on green"]
    out = loaded(batch | {"task": tasks})
    for b, task in enumerate(tasks):
        expected = _expected(raw[b], task, edge_method,
                             empty if edge_method == "silhouette" else None)
        for cam in CAMERAS:
            got = out[f"observation.images.{cam}"][b].permute(1, 2, 0).numpy() * 255
            np.testing.assert_array_equal(got.round().astype(np.uint8), expected[cam])
            assert expected[cam][..., 0].any() and expected[cam][..., 1].any()
    assert not np.array_equal(out["observation.images.front_left"][0],
                              out["observation.images.front_left"][1])


def test_views_pass_through_and_frames_are_checked(frames):
    raw, _, batch = frames
    pipeline = _pipeline(DispatcherStep(cameras=list(CAMERAS)))
    views = pipeline(batch | {"task": "stack green on red"})
    again = pipeline(views)  # already views: no task needed, nothing changes
    for key in batch:
        assert again[key].equal(views[key])
    single = pipeline({k: v[0] for k, v in batch.items()} | {"task": "stack green on red"})
    assert single["observation.images.front_left"].equal(views["observation.images.front_left"][0])
    with pytest.raises(ValueError, match="needs the task text"):
        pipeline(batch)
    with pytest.raises(ValueError, match="lacks observation.images.back_left"):
        pipeline({"observation.images.front_left": batch["observation.images.front_left"],
                  "task": "stack green on red"})
    small = {k: v[:, :, :32, :32] for k, v in batch.items()}
    with pytest.raises(ValueError, match="--env.image_size=64"):
        pipeline(small | {"task": "stack green on red"})
    with pytest.raises(ValueError, match="cannot parse task"):
        pipeline(batch | {"task": "stack pink on red"})
    uncalibrated = _pipeline(DispatcherStep(cameras=list(CAMERAS), edge_method="silhouette"))
    with pytest.raises(ValueError, match="empty workspace"):
        uncalibrated(batch | {"task": "stack green on red"})
