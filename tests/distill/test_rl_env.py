import numpy as np
import pytest

from de_distill.distill.rl_env import ProgramEpisodes, RandomTask, make_finetune_env
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.objects import COLOURS
from de_distill.sim.task import is_stacked
from de_distill.teachers.scripted import expert_action
from tests.sim.helpers import park_hand, place

OPEN = np.array([0.0, 0.0, 0.0, 0.0, -1.0], dtype=np.float32)


def _program_env(fraction: float, call_steps: int = 40) -> ProgramEpisodes:
    base = RGBStackingEnv(render_images=False, terminate_on_success=False,
                          max_steps=3 * call_steps)
    return ProgramEpisodes(RandomTask(base, ("green-on-red",), ("cubes",)),
                           ("triple-stack", "two-towers"), fraction, call_steps)


def _stack_by_hand(env, task: StackTask) -> None:
    scene = env.unwrapped.scene
    xyz = scene.object_pos(task.bottom)
    xyz[2] = scene.object_vertices(task.bottom)[:, 2].max() + 0.0254
    place(env.unwrapped, task.top, xyz)
    park_hand(env.unwrapped, (0.6, 0.1, 0.4))


def _step_until_a_call_ends(env):
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(OPEN)
        if info["call_end"] >= 0:
            return terminated, truncated, info
    raise AssertionError("no call ended")


def test_program_episodes_switch_calls_on_success_and_end_on_the_last():
    env = _program_env(fraction=1.0)
    _, info = env.reset(seed=0)
    base = env.unwrapped
    program = env._cursor.program
    assert info["job"] == f"{program.name}:1" and info["call_end"] == -1
    # a random order of the scene's objects; four-object programs get the four-objects scene
    assert base.config.condition == ("four-objects" if program.objects == 4 else "none")
    assert base.task == StackTask(*program.calls[0].args)
    _stack_by_hand(env, base.task)
    terminated, truncated, info = _step_until_a_call_ends(env)
    assert (terminated, truncated, info["call_end"]) == (False, False, 1)
    assert info["ended_job"] == f"{program.name}:1" and info["job"] == f"{program.name}:2"
    assert base.task == StackTask(*program.calls[1].args)
    _stack_by_hand(env, base.task)
    terminated, truncated, info = _step_until_a_call_ends(env)
    assert (terminated, truncated, info["call_end"], info["success"]) == (True, False, 1, True)
    names = {env.reset()[1]["job"].split(":")[0] for _ in range(12)}
    assert names == {"triple-stack", "two-towers"}


def test_a_call_that_knocks_an_earlier_stack_over_does_not_succeed():
    env = _program_env(fraction=1.0, call_steps=30)
    env.reset(seed=0)
    base = env.unwrapped
    first = base.task
    _stack_by_hand(env, first)
    _step_until_a_call_ends(env)
    place(base, first.top, (0.5, -0.12, 0.08))  # the first stack knocked over...
    _stack_by_hand(env, base.task)  # ... and the second call's own stack made
    terminated, truncated, info = _step_until_a_call_ends(env)
    assert (terminated, truncated, info["call_end"], info["success"]) == (False, True, 0, False)


def test_single_pairs_are_one_call_episodes():
    env = _program_env(fraction=0.0, call_steps=20)
    _, info = env.reset(seed=1)
    assert info["job"] == "green-on-red" and env.unwrapped.config.condition == "none"
    terminated, truncated, info = _step_until_a_call_ends(env)  # the idle hand times out
    assert (terminated, truncated, info["call_end"], info["ended_job"]) == (
        False, True, 0, "green-on-red")
    env.reset()
    _stack_by_hand(env, env.unwrapped.task)
    terminated, truncated, info = _step_until_a_call_ends(env)
    assert (terminated, truncated, info["call_end"]) == (True, False, 1)


def test_program_episodes_need_an_environment_that_does_not_end_them():
    with pytest.raises(ValueError, match="terminate_on_success=False"):
        ProgramEpisodes(RGBStackingEnv(render_images=False), ("triple-stack",), 0.5, 40)
    with pytest.raises(ValueError, match=r"max_steps>=120"):
        ProgramEpisodes(RGBStackingEnv(render_images=False, terminate_on_success=False,
                                       max_steps=100), ("four-stack",), 0.5, 40)


def test_the_views_follow_the_programs_calls():
    """The dispatcher's masks switch to the next call's objects when the program moves on."""
    env = make_finetune_env(pairs=("green-on-red",), sets=("cubes",), representation="mask",
                            backend="sim", cameras=("front_left",), max_steps=30,
                            programs=("triple-stack",), program_fraction=1.0)
    env.reset(seed=0)
    base = env.unwrapped
    _stack_by_hand(env, base.task)
    for _ in range(30):
        obs, _, _, _, info = env.step(OPEN)
        if info["call_end"] >= 0:
            break
    labels = base.scene.segmentation()["front_left"]
    for channel, name in enumerate((base.task.top, base.task.bottom)):
        np.testing.assert_array_equal(obs["views"][0, ..., channel] > 0,
                                      labels == COLOURS.index(name) + 1)
    env.close()


def test_expert_labels_are_the_scripted_experts_actions_for_the_observation_returned():
    env = make_finetune_env(pairs=("green-on-red",), sets=("cubes",), representation="mask",
                            backend="sim", cameras=("front_left",), max_steps=30,
                            programs=(), expert_labels=True)
    _, info = env.reset(seed=0)
    base = env.unwrapped
    np.testing.assert_array_equal(info["expert_action"], expert_action(base.scene, base.task))
    for _ in range(3):
        _, _, _, _, info = env.step(info["expert_action"])
    np.testing.assert_array_equal(info["expert_action"], expert_action(base.scene, base.task))
    assert info["expert_action"][:3].any()  # the expert is on its way to the green object
    env.close()


def test_switch_starts_begin_at_a_later_call_with_the_earlier_stacks_built():
    base = RGBStackingEnv(render_images=False, terminate_on_success=False, max_steps=120)
    env = ProgramEpisodes(RandomTask(base, ("green-on-red",), ("cubes",)), ("four-stack",),
                          1.0, 40, switch_starts=1.0)
    starts = set()
    for seed in range(6):
        _, info = env.reset(seed=seed)
        program, k = env._cursor.program, env._cursor.index
        starts.add(k)
        assert info["job"] == f"four-stack:{k + 1}" and k >= 1
        assert base.task == StackTask(*program.calls[k].args)
        assert all(is_stacked(base.scene, StackTask(*call.args), ignore_robot=True)
                   for call in program.calls[:k])
    assert starts == {1, 2}
