import re

import pytest

from de_distill.sim import RGBStackingEnv
from de_distill.sim.objects import check_object_set, shape_parameters, shape_pool


def _axes(object_id: str) -> set[str]:
    return set(re.sub(r"^[a-z]+", "", object_id))


def test_a_pool_of_axes_holds_exactly_the_objects_deformed_along_them():
    assert len(shape_pool("train")) == 103 and len(shape_pool("heldout")) == 36
    for pool in ("train", "heldout"):
        for axis in "2356":
            chosen = shape_pool(f"{pool}:{axis}")
            assert chosen and all(axis in _axes(i) for i in chosen)
            assert set(chosen) == {i for i in shape_pool(pool) if axis in _axes(i)}
    assert set(shape_pool("train:35")) == set(shape_pool("train:3")) | set(shape_pool("train:5"))


@pytest.mark.parametrize("axis,changed", [("2", lambda p: p["sds"] > 4),
                                          ("3", lambda p: p["shr"] > 0),
                                          ("5", lambda p: p["shy"] > 0),
                                          ("6", lambda p: p["scz"] > 60)])
def test_each_axis_changes_the_parameter_it_is_named_for(axis, changed):
    """The held-out objects deformed along one axis only: each differs from the cube there."""
    assert all(changed(shape_parameters(i)) for i in shape_pool(f"heldout:{axis}"))
    assert not changed(shape_parameters("s0"))


@pytest.mark.parametrize("name,message", [
    ("train:4", "unknown shape axes 4"),
    ("heldout:78", "holds 0 objects; an episode needs 3"),
    ("cubes:3", "unknown object set 'cubes:3'"),
    ("set9", "or POOL:AXES"),
])
def test_bad_pools_are_refused_in_one_line(name, message):
    with pytest.raises(ValueError, match=message):
        check_object_set(name)


def test_an_episode_of_a_pool_draws_its_objects_from_it():
    env = RGBStackingEnv(object_set="heldout:5", render_images=False)
    for seed in range(3):
        _, info = env.reset(seed=seed)
        assert set(info["objects"].values()) <= set(shape_pool("heldout:5"))
