import numpy as np
import pytest

from de_distill.dispatcher import Dispatcher, make_segmenter
from de_distill.sim import RGBStackingEnv
from de_distill.sim.arena import CAMERA_NAMES
from tests.dispatcher.tiny_owlvit import build_tiny_owlvit


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    return build_tiny_owlvit(tmp_path_factory.mktemp("owlvit"))


def test_owlvit_end_to_end_on_a_tiny_model(tiny_model):
    env = RGBStackingEnv(object_set="cubes")
    obs, _ = env.reset(seed=0)
    images = {c: obs[c] for c in CAMERA_NAMES}
    segmenter = make_segmenter("owlvit", model=str(tiny_model), threshold=0.0)
    masks = segmenter.segment(images, ["red", "blue"])
    for cam in CAMERA_NAMES:
        assert masks[cam].shape == (2, 64, 64) and masks[cam].dtype == bool
        for k in range(2):  # threshold 0: every query gets its best box, a filled rectangle
            ys, xs = np.nonzero(masks[cam][k])
            assert len(ys) > 0
            assert masks[cam][k][ys.min():ys.max() + 1, xs.min():xs.max() + 1].all()
    again = segmenter.segment(images, ["red", "blue"])
    for cam in CAMERA_NAMES:
        np.testing.assert_array_equal(masks[cam], again[cam])
    d = Dispatcher(segmenter)
    d.set_task("stack red on blue")
    views = d.views(images)
    assert views["front_left"].shape == (64, 64, 3) and views["front_left"][..., 2].any()


def test_owlvit_threshold_is_the_score_a_box_must_beat(tiny_model):
    import torch

    env = RGBStackingEnv(object_set="cubes")
    obs, _ = env.reset(seed=0)
    image = {"cam": obs["front_left"]}
    segmenter = make_segmenter("owlvit", model=str(tiny_model))
    inputs = segmenter.processor(text=[["a red object"]], images=[image["cam"]],
                                 return_tensors="pt")
    with torch.no_grad():  # the model's best score for the query, computed as a user would
        best = float(torch.sigmoid(segmenter.model(**inputs).logits).max())
    segmenter.threshold = best - 1e-4
    assert segmenter.segment(image, ["red"])["cam"].any()
    segmenter.threshold = best + 1e-4
    assert not segmenter.segment(image, ["red"])["cam"].any()


def test_owlvit_missing_weights_error(tmp_path):
    with pytest.raises(ValueError, match="cannot load OWL-ViT.*local DIR"):
        make_segmenter("owlvit", model=str(tmp_path / "nowhere"))
