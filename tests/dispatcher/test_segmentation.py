import av
import cv2
import numpy as np
import pytest

from de_distill.dispatcher import ColorSegmenter, Dispatcher, SimSegmenter, make_segmenter
from de_distill.sim import RGBStackingEnv
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.objects import TEST_TRIPLETS

COLOURS = ["red", "green", "blue"]


def _unoccluded(labels: np.ndarray, k: int) -> bool:
    """Object label k is visible, at least 10 px, and borders no other object."""
    mask = labels == k
    if mask.sum() < 10:
        return False
    grown = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    neighbours = set(np.unique(labels[grown])) - {0, k}
    return not neighbours


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def _video_round_trip(frames: list[np.ndarray]) -> list[np.ndarray]:
    import io

    buf = io.BytesIO()
    with av.open(buf, "w", format="mp4") as out:
        stream = out.add_stream("libx264", rate=20)
        stream.width, stream.height, stream.pix_fmt = 64, 64, "yuv420p"
        for f in frames:
            out.mux(stream.encode(av.VideoFrame.from_ndarray(f, format="rgb24")))
        out.mux(stream.encode())
    buf.seek(0)
    with av.open(buf) as inp:
        return [f.to_ndarray(format="rgb24") for f in inp.decode(video=0)]


@pytest.mark.parametrize("object_set", list(TEST_TRIPLETS))
def test_color_backend_matches_sim_ground_truth(object_set):
    env = RGBStackingEnv(object_set=object_set)
    colour, sim = ColorSegmenter(), SimSegmenter(env.scene)
    raw, video, checked = [], [], 0
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        images = {c: obs[c] for c in CAMERA_NAMES}
        labels = env.scene.segmentation()
        truth = sim.segment(images, COLOURS, obs["physics"])
        decoded = _video_round_trip([images[c] for c in CAMERA_NAMES])
        found = colour.segment(images, COLOURS)
        found_video = colour.segment(dict(zip(CAMERA_NAMES, decoded, strict=True)), COLOURS)
        for cam in CAMERA_NAMES:
            for k in range(3):
                if _unoccluded(labels[cam], k + 1):
                    raw.append(_iou(truth[cam][k], found[cam][k]))
                    video.append(_iou(truth[cam][k], found_video[cam][k]))
                    checked += 1
    assert checked >= 8
    assert min(raw) >= 0.9, raw
    # 4:2:0 video halves the colour resolution: at 64 px small objects lose border pixels.
    assert np.mean(video) >= 0.9, video
    assert min(video) >= 0.7, video


def test_sim_backend_re_renders_a_recorded_state_exactly():
    env = RGBStackingEnv(object_set="set2")
    obs, _ = env.reset(seed=5)
    images = {c: obs[c] for c in CAMERA_NAMES}
    state = obs["physics"].copy()
    first = SimSegmenter(env.scene).segment(images, ["red", "blue"], state)
    env.reset(seed=6)  # the scene moves on; the recorded state brings it back
    again = SimSegmenter(env.scene).segment(images, ["red", "blue"], state)
    for cam in CAMERA_NAMES:
        np.testing.assert_array_equal(first[cam], again[cam])
        assert first[cam].shape == (2, 64, 64) and first[cam].dtype == bool
    with pytest.raises(ValueError, match="needs the physics state"):
        SimSegmenter(env.scene).segment(images, ["red"])
    with pytest.raises(ValueError, match="not in this scene"):
        SimSegmenter(env.scene).segment(images, ["yellow"], state)


def test_median_filter_is_a_majority_vote():
    img = np.zeros((16, 16, 3), np.uint8)
    img[4:12, 4:12] = (220, 20, 20)
    img[1, 1] = (220, 20, 20)  # isolated speck: removed
    img[8, 8] = (128, 128, 128)  # hole inside the square: filled
    mask = ColorSegmenter().segment({"c": img}, ["red"])["c"][0]
    assert not mask[1, 1] and mask[8, 8] and mask[5:11, 5:11].all()
    raw = ColorSegmenter(median_filter=0).segment({"c": img}, ["red"])["c"][0]
    assert raw[1, 1] and not raw[8, 8]


def test_unknown_backend_and_colour():
    with pytest.raises(ValueError, match="choose from color, owlvit, sim"):
        make_segmenter("sam")
    with pytest.raises(ValueError, match="not 'purple'"):
        ColorSegmenter().segment({"x": np.zeros((8, 8, 3), np.uint8)}, ["purple"])


def test_dispatcher_views_follow_the_task():
    env = RGBStackingEnv(object_set="cubes")
    obs, _ = env.reset(seed=0)
    images = {c: obs[c] for c in CAMERA_NAMES}
    labels = env.scene.segmentation()
    d = Dispatcher(ColorSegmenter())
    d.set_task("stack green on red")
    views = d.views(images)
    for cam in CAMERA_NAMES:
        v = views[cam]
        assert v.shape == (64, 64, 3) and v.dtype == np.uint8
        assert set(np.unique(v)) <= {0, 255}
        assert _iou(v[..., 0] > 0, labels[cam] == 2) > 0.9  # green is label 2
        assert _iou(v[..., 1] > 0, labels[cam] == 1) > 0.9  # red is label 1
        assert v[..., 2].sum() > 0
    d.set_task("stack red on green")
    swapped = d.views(images)
    for cam in CAMERA_NAMES:
        np.testing.assert_array_equal(swapped[cam][..., 0], views[cam][..., 1])


def _background_scene(env: RGBStackingEnv, name: str):
    from de_distill.sim.arena import SceneLayout
    from de_distill.sim.backgrounds import BACKGROUNDS
    from de_distill.sim.scene import Scene

    scene = Scene(SceneLayout(env.scene.layout.objects, BACKGROUNDS[name]), 64)
    scene.set_state(env.scene.get_state())
    return scene


def test_silhouette_views_do_not_change_with_the_background():
    from de_distill.dispatcher import scene_dispatcher

    env = RGBStackingEnv(object_set="set1")
    checked = 0
    for seed in range(2):
        obs, _ = env.reset(seed=seed)
        plain = scene_dispatcher(env.scene, "sim", "mask+edge", "silhouette", CAMERA_NAMES)
        plain.set_task("stack red on blue")
        reference = plain.views({c: obs[c] for c in CAMERA_NAMES}, obs["physics"])
        for name in ("fine-checker", "red-walls"):
            scene = _background_scene(env, name)
            for backend in ("sim", "color"):
                d = scene_dispatcher(scene, backend, "mask+edge", "silhouette", CAMERA_NAMES)
                d.set_task("stack red on blue")
                scene.set_state(obs["physics"])
                views = d.views(scene.render(), obs["physics"])
                for cam in CAMERA_NAMES:
                    a, b = reference[cam] > 0, views[cam] > 0
                    if backend == "sim":  # geometry only: exactly the plain scene's
                        np.testing.assert_array_equal(a, b)
                    else:
                        assert _iou(a[..., :2], b[..., :2]) > 0.85, (name, cam)
                        assert _iou(a[..., 2], b[..., 2]) > 0.7, (name, cam)
                    checked += 1
            scene.close()
    assert checked == 2 * 2 * 2 * 3


def test_the_colour_backend_keeps_walls_of_an_objects_colour_out_of_its_mask():
    env = RGBStackingEnv(object_set="cubes")
    obs, _ = env.reset(seed=4)
    scene = _background_scene(env, "red-walls")
    images = scene.render()
    truth = scene.segmentation()
    plain_colour = ColorSegmenter().segment(images, ["red"])
    confined = ColorSegmenter(empty=scene.render_empty()).segment(images, ["red"])
    for cam in CAMERA_NAMES:
        red = truth[cam] == 1
        assert _iou(plain_colour[cam][0], red) < 0.5  # the red walls become "the red object"
        assert _iou(confined[cam][0], red) > 0.85
    with pytest.raises(ValueError, match="empty workspace for camera 'front_left'"):
        ColorSegmenter().segment_foreground(images, ["red"])
    scene.close()


def test_only_sim_masks_with_silhouette_edges_or_none_read_the_physics_alone():
    from de_distill.dispatcher.dispatcher import reads_physics_only

    assert reads_physics_only("sim", "mask+edge", "silhouette")
    assert reads_physics_only("sim", "mask", "canny")  # no edge channel: no image read
    assert not reads_physics_only("sim", "mask+edge", "canny")
    assert not reads_physics_only("color", "mask", "silhouette")
