import numpy as np
import pytest

from de_distill.cli import main
from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.recording import read_metadata
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.env import STATE_NAMES
from de_distill.teachers import make_teacher
from de_distill.teachers.rollout import PolicyError, run_episode
from tests.before_load import before_wrist_load
from tests.tiny_act import train_tiny_act


def _actions(env, teacher, steps: int) -> np.ndarray:
    obs, _ = env.reset(seed=0)
    teacher.reset(StackTask())
    actions = []
    for _ in range(steps):
        actions.append(teacher.act(obs))
        obs, *_ = env.step(actions[-1])
    return np.array(actions)


def test_a_lerobot_policy_from_before_the_wrist_load_reads_the_leading_state(tmp_path):
    """ACT trained on 8-component states acts on today's 11: it is given the first eight."""
    data = collect(CollectConfig(out=str(tmp_path / "data"), episodes=1), progress=False)
    old = train_tiny_act(before_wrist_load(data, tmp_path), tmp_path / "act")
    teacher = make_teacher(f"lerobot:{old}")
    assert tuple(teacher.config.input_features["observation.state"].shape) == (8,)
    env = RGBStackingEnv(object_set="cubes")
    actions = _actions(env, teacher, 3)
    assert env.observation_space["state"].shape == (len(STATE_NAMES),)
    assert actions.shape == (3, 5) and np.isfinite(actions).all()

def test_lerobot_policy_directory_as_teacher(act_dir):
    teacher = make_teacher(f"lerobot:{act_dir}")
    assert teacher.name == "lerobot:act"
    env = RGBStackingEnv(object_set="cubes")
    # 6 steps: one and a half of ACT's 4-action chunks, so a queue left over from the first
    # episode would change the second one's start unless reset() clears it
    first, second = _actions(env, teacher, 6), _actions(env, teacher, 6)
    assert first.shape == (6, 5) and np.isfinite(first).all()
    np.testing.assert_array_equal(first, second)
    assert len({tuple(a) for a in first}) > 1  # it acts on what it sees, not a constant
    obs, _ = env.reset(seed=1)
    a = make_teacher(f"lerobot:{act_dir}")
    b = make_teacher(f"lerobot:{act_dir}")
    for t in (a, b):
        t.reset(StackTask())
    action = a.act(obs)
    assert action.shape == (5,) and np.all(np.isfinite(action))
    np.testing.assert_allclose(action, b.act(obs), atol=1e-6)


@pytest.mark.slow
def test_collect_with_a_lerobot_teacher(act_dir, tmp_path):
    out = tmp_path / "act_episodes"
    assert main(["collect", "--teacher", f"lerobot:{act_dir}", "--episodes", "1",
                 "--out", str(out)]) == 0
    assert read_metadata(out)["episodes"][0]["teacher"] == "lerobot:act"


def test_lerobot_teacher_errors(act_dir, tmp_path):
    with pytest.raises(ValueError, match="no config.json"):
        make_teacher(f"lerobot:{tmp_path}")
    with pytest.raises(ValueError, match="bad key mapping"):
        make_teacher(f"lerobot:{act_dir}#observation.state")
    teacher = make_teacher(f"lerobot:{act_dir}#observation.state=nope")
    with pytest.raises(PolicyError, match="'lerobot:act' raised at step 0.*map it"):
        run_episode(RGBStackingEnv(object_set="cubes"), teacher, seed=0, task=StackTask())
