import json

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from de_distill.cli import main
from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.features import ACTION, PHYSICS, camera_key
from de_distill.datasets.reading import read_episode
from de_distill.datasets.recording import is_dataset, read_metadata
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.sim import RGBStackingEnv
from de_distill.sim.arena import CAMERA_NAMES


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("render") / "expert"
    return collect(CollectConfig(out=str(out), sets=("set1", "cubes"), episodes=2), progress=False)


def _load(root):
    return LeRobotDataset(f"local/{root.name}", root=root, video_backend="pyav")


def test_sim_render_is_exact_and_carries_everything(recording, tmp_path):
    out = render_dataset(RenderConfig(input=str(recording), out=str(tmp_path / "views"),
                                      backend="sim"), progress=False)
    src, dst = _load(recording), _load(out)
    assert dst.num_episodes == src.num_episodes and len(dst) == len(src)
    for key in CAMERA_NAMES:
        assert dst.meta.features[camera_key(key)]["dtype"] == "image"
    a, b = read_episode(src, 0), read_episode(dst, 0)
    for key in (ACTION, PHYSICS, "observation.state", "next.reward", "next.success"):
        np.testing.assert_array_equal(a[key], b[key])
    meta = read_metadata(out)["episodes"][0]
    env = RGBStackingEnv(object_set=meta["object_set"])
    env.reset(seed=meta["seed"])
    labels = {n: k + 1 for k, n in enumerate(env.scene.object_names)}
    for t in (0, 40, len(b[ACTION]) - 1):
        env.scene.set_state(b[PHYSICS][t])
        seg = env.scene.segmentation()
        for cam in CAMERA_NAMES:
            view = b[camera_key(cam)][t]
            assert set(np.unique(view)) <= {0, 255}
            np.testing.assert_array_equal(view[..., 0] > 0, seg[cam] == labels["red"])
            np.testing.assert_array_equal(view[..., 1] > 0, seg[cam] == labels["blue"])
    info = json.loads((out / "meta" / "de_distill.json").read_text())
    assert info["backend"] == "sim" and info["representation"] == "mask+edge"
    assert info["derived_from"] == str(recording.resolve())


def test_color_render_with_task_override(recording, tmp_path):
    out = render_dataset(RenderConfig(input=str(recording), out=str(tmp_path / "swap"),
                                      backend="color", representation="pointer+edge",
                                      task="stack green on red"), progress=False)
    dst = _load(out)
    assert dst[0]["task"] == "stack green on red"
    views = read_episode(dst, 1)[camera_key("front_left")]
    blobs = (views[..., 0] > 0).sum(axis=(1, 2))
    assert set(np.unique(blobs)) <= {0, 9, 15, 20, 25} and blobs.max() == 25


def test_render_a_dataset_this_project_did_not_write(tmp_path):
    """A LeRobot dataset made with LeRobot's own API, other camera names, no physics."""
    env = RGBStackingEnv(object_set="cubes", cameras=("front_left",))
    obs, _ = env.reset(seed=0)
    features = {"observation.images.top": {"dtype": "image", "shape": (64, 64, 3),
                                           "names": ["height", "width", "channels"]},
                "observation.state": {"dtype": "float32", "shape": (2,), "names": None},
                "action": {"dtype": "float32", "shape": (2,), "names": None}}
    foreign = LeRobotDataset.create("someone/else", fps=10, features=features,
                                    root=tmp_path / "foreign", use_videos=False)
    for t in range(5):
        foreign.add_frame({"observation.images.top": obs["front_left"],
                           "observation.state": np.full(2, t, np.float32),
                           "action": np.zeros(2, np.float32), "task": "Put red onto blue"})
    foreign.save_episode()
    foreign.finalize()
    with pytest.raises(ValueError, match="--backend sim needs the physics state"):
        render_dataset(RenderConfig(input=str(tmp_path / "foreign"), out=str(tmp_path / "x"),
                                    backend="sim"), progress=False)
    out = render_dataset(RenderConfig(input=str(tmp_path / "foreign"), out=str(tmp_path / "v"),
                                      backend="color"), progress=False)
    data = read_episode(_load(out), 0)
    with pytest.raises(ValueError, match="from at least 10 episodes; .* has 1: use --edges canny"):
        render_dataset(RenderConfig(input=str(tmp_path / "foreign"), out=str(tmp_path / "s"),
                                    backend="color", edges="silhouette"), progress=False)
    auto = render_dataset(RenderConfig(input=str(tmp_path / "foreign"), out=str(tmp_path / "a"),
                                       backend="color", edges="auto"), progress=False)
    assert read_metadata(auto)["edges"] == "canny"  # too few episodes for an empty workspace
    assert data["observation.images.top"].shape == (5, 64, 64, 3)
    np.testing.assert_array_equal(data["observation.state"][:, 0], np.arange(5))
    assert (data["observation.images.top"][..., 0] > 0).any()  # red found
    assert _load(out)[0]["task"] == "stack red on blue"


def test_silhouette_edges_are_the_foregrounds_outlines(recording, tmp_path):
    from de_distill.dispatcher.filters import silhouette_filter
    from de_distill.sim.arena import SceneLayout
    from de_distill.sim.objects import object_spec
    from de_distill.sim.scene import Scene

    canny = render_dataset(RenderConfig(input=str(recording), out=str(tmp_path / "canny"),
                                        edges="canny"), progress=False)
    out = render_dataset(RenderConfig(input=str(recording), out=str(tmp_path / "outline"),
                                      edges="silhouette"), progress=False)
    assert read_metadata(out)["edges"] == "silhouette" and read_metadata(canny)["edges"] == "canny"
    episode = read_metadata(recording)["episodes"][1]
    scene = Scene(SceneLayout(tuple((n, object_spec(i)) for n, i in episode["objects"].items())))
    source, views, plain = (read_episode(_load(d), 1) for d in (recording, out, canny))
    for t in (0, 60):
        scene.set_state(source[PHYSICS][t])
        for cam, labels in scene.foreground().items():
            np.testing.assert_array_equal(views[camera_key(cam)][t][..., 2],
                                          silhouette_filter(labels))
            np.testing.assert_array_equal(views[camera_key(cam)][t][..., :2],
                                          plain[camera_key(cam)][t][..., :2])  # same masks
    scene.close()
    assert main(["render", "--input", str(recording), "--out", str(tmp_path / "o"),
                 "--backend", "owlvit", "--owlvit-model", "x", "--edges", "silhouette"]) == 2


def test_render_bad_inputs(tmp_path, capsys, recording):
    assert main(["render", "--input", str(tmp_path / "nothing"), "--out", str(tmp_path / "o")]) == 2
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert main(["render", "--input", str(tmp_path / "empty"), "--out", str(tmp_path / "o")]) == 2
    assert "not a LeRobot dataset" in capsys.readouterr().err
    assert main(["render", "--input", str(recording), "--out", str(tmp_path / "o"),
                 "--backend", "owlvit"]) == 2
    assert "--owlvit-model" in capsys.readouterr().err
    assert not is_dataset(tmp_path / "o")
    with pytest.raises(SystemExit):
        main(["render", "--input", str(recording), "--out", str(tmp_path / "o"),
              "--representation", "rgb"])


def test_the_default_edges_are_silhouettes_with_the_sim_backend(views):
    """``--edges auto``, the default: the sim backend knows the foreground."""
    assert RenderConfig(input="x", out="y").edges == "auto"
    assert read_metadata(views)["edges"] == "silhouette"


def test_views_at_another_size_are_rendered_from_the_physics(recording, tmp_path, capsys):
    """``--image-size 128`` on 64 px recordings: the sim masks at 128 px from the physics."""
    out = tmp_path / "big"
    assert main(["render", "--input", str(recording), "--out", str(out),
                 "--image-size", "128"]) == 0
    b = read_episode(_load(out), 0)
    meta = read_metadata(out)
    assert meta["image_size"] == 128
    env = RGBStackingEnv(object_set=meta["episodes"][0]["object_set"], image_size=128)
    env.reset(seed=meta["episodes"][0]["seed"])
    labels = {n: k + 1 for k, n in enumerate(env.scene.object_names)}
    for t in (0, len(b[ACTION]) - 1):
        env.scene.set_state(b[PHYSICS][t])
        seg = env.scene.segmentation()
        for cam in CAMERA_NAMES:
            view = b[camera_key(cam)][t]
            assert view.shape == (128, 128, 3)
            np.testing.assert_array_equal(view[..., 0] > 0, seg[cam] == labels["red"])
            np.testing.assert_array_equal(view[..., 1] > 0, seg[cam] == labels["blue"])
    capsys.readouterr()
    for flags, message in ((["--backend", "color", "--image-size", "128"], "only --backend sim"),
                           (["--image-size", "100"], "multiple of 16")):
        assert main(["render", "--input", str(recording), "--out", str(tmp_path / "o"),
                     *flags]) == 2
        assert message in capsys.readouterr().err
    assert not is_dataset(tmp_path / "o")


def test_a_camera_nobody_recorded_is_viewed_from_the_physics(recording, tmp_path, capsys):
    """``--extra-cameras wrist``: the hand's camera, which collect does not record, rendered
    from the recorded physics beside the recorded cameras' views."""
    from de_distill.sim.arena import WRIST_CAMERA

    out = tmp_path / "wrist"
    assert main(["render", "--input", str(recording), "--out", str(out),
                 "--extra-cameras", WRIST_CAMERA]) == 0
    b = read_episode(_load(out), 0)
    meta = read_metadata(out)["episodes"][0]
    env = RGBStackingEnv(object_set=meta["object_set"])
    env.reset(seed=meta["seed"])
    labels = {n: k + 1 for k, n in enumerate(env.scene.object_names)}
    red_seen = 0
    for t in (0, 40, len(b[ACTION]) - 1):
        env.scene.set_state(b[PHYSICS][t])
        seg = env.scene.segmentation((*CAMERA_NAMES, WRIST_CAMERA))
        for cam in (*CAMERA_NAMES, WRIST_CAMERA):
            view = b[camera_key(cam)][t]
            np.testing.assert_array_equal(view[..., 0] > 0, seg[cam] == labels["red"])
            np.testing.assert_array_equal(view[..., 1] > 0, seg[cam] == labels["blue"])
        red_seen += int((b[camera_key(WRIST_CAMERA)][t][..., 0] > 0).sum())
    assert red_seen > 50  # the wrist sees the object it grasps
    capsys.readouterr()
    for flags, message in ((["--extra-cameras", "top"], "no such camera"),
                           (["--extra-cameras", "front_left"], "recorded it already"),
                           (["--extra-cameras", WRIST_CAMERA, "--backend", "color"],
                            "needs --backend sim with silhouette edges"),
                           (["--extra-cameras", WRIST_CAMERA, "--edges", "canny"],
                            "needs --backend sim with silhouette edges")):
        assert main(["render", "--input", str(recording), "--out", str(tmp_path / "o"),
                     *flags]) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
    assert not is_dataset(tmp_path / "o")
    masks_only = tmp_path / "wrist_masks"  # no edge channel: the edge method reads no image
    assert main(["render", "--input", str(recording), "--out", str(masks_only), "--extra-cameras",
                 WRIST_CAMERA, "--edges", "canny", "--representation", "mask"]) == 0
    b = read_episode(_load(masks_only), 0)
    assert b[camera_key(WRIST_CAMERA)][..., 0].any()
    assert not b[camera_key(WRIST_CAMERA)][..., 2].any()
