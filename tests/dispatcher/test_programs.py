import numpy as np
import pytest

from de_distill.dispatcher import ExecutorCall
from de_distill.dispatcher.programs import ProgramCursor, make_program
from de_distill.eval.programs import run_program
from de_distill.sim import EnvConfig, RGBStackingEnv, StackTask
from de_distill.teachers import Teacher, make_teacher
from tests.sim.helpers import park_hand, place


def test_programs_call_the_stack_executor_in_sequence():
    towers = make_program("two-towers", ("red", "blue", "green", "magenta"))
    assert towers.calls == (ExecutorCall("stack", ("red", "blue")),
                            ExecutorCall("stack", ("green", "magenta")))
    triple = make_program("triple-stack", ("red", "blue", "green"))
    assert triple.calls[1] == ExecutorCall("stack", ("green", "red"))
    assert triple.goal == (("red", "blue"), ("green", "red"))


@pytest.mark.parametrize("name,objects,message", [
    ("pyramid", ("red", "blue", "green"), "choose from two-towers"),
    ("triple-stack", ("red", "blue"), "takes 3 different objects"),
    ("two-towers", ("red", "red", "blue", "green"), "takes 4 different"),
])
def test_bad_programs(name, objects, message):
    with pytest.raises(ValueError, match=message):
        make_program(name, objects)


def test_cursor_switches_on_success_or_time_limit():
    program = make_program("triple-stack", ("red", "blue", "green"))
    on_success = ProgramCursor(program, "success", time_limit=50)
    assert not on_success.update(False)
    assert on_success.update(True) and on_success.index == 1
    assert not on_success.update(True)  # the last call never switches
    on_time = ProgramCursor(program, "time", time_limit=3)
    assert [on_time.update(True) for _ in range(3)] == [False, False, True]
    with pytest.raises(ValueError, match="choose from success, time"):
        ProgramCursor(program, "never")


class _Teleporter(Teacher):
    """An executor that stacks by hand: each call's top prop is put on its bottom one when
    the call starts, the hand parked high, then it holds still (its outcome is certain)."""

    name = "teleporter"

    def bind(self, env: RGBStackingEnv) -> None:
        self._env = env

    def reset(self, task: StackTask) -> None:
        scene = self._env.scene
        bottom = scene.object_vertices(task.bottom)
        top = scene.object_vertices(task.top)
        xyz = scene.object_pos(task.bottom)
        xyz[2] = bottom[:, 2].max() + (top[:, 2].max() - top[:, 2].min()) / 2 + 4e-4
        place(self._env, task.top, xyz)
        park_hand(self._env, (0.6, 0.1, 0.4))

    def act(self, observation):
        return np.array([0.0, 0.0, 0.0, 0.0, -1.0], dtype=np.float32)


class _Idle(_Teleporter):
    name = "idle"

    def reset(self, task: StackTask) -> None:
        pass


def _program_env(condition: str) -> RGBStackingEnv:
    return RGBStackingEnv(object_set="cubes", condition=condition, render_images=False,
                          terminate_on_success=False, max_steps=600)


HOLD_STEPS = EnvConfig().success_hold_steps
PROGRAM_CASES = [("triple-stack", ("red", "blue", "green"), "none"),
                 ("two-towers", ("red", "blue", "green", "magenta"), "four-objects")]


@pytest.mark.parametrize("name,objects,condition", PROGRAM_CASES)
@pytest.mark.parametrize("switch,steps", [("success", 2 * HOLD_STEPS), ("time", 300 + HOLD_STEPS)])
def test_programs_switch_calls_and_judge_the_goal(name, objects, condition, switch, steps):
    env = _program_env(condition)
    program = make_program(name, objects)
    for policy, success in ((_Teleporter(), True), (_Idle(), False)):
        policy.bind(env)
        result = run_program(env, policy, program, seed=0, switch=switch)
        assert result.success is success and result.calls_succeeded == (success, success)
        assert result.steps == (steps if success else 600)  # the whole budget without success


def test_programs_run_with_the_scripted_executor_at_a_high_rate():
    """The expert as executor, pooled over programs, switch rules and seeds: a rate with a
    margin, since one episode's fate differs between instruction sets."""
    results = []
    for name, objects, condition in PROGRAM_CASES:
        env = _program_env(condition)
        expert = make_teacher("scripted")
        expert.bind(env)
        results += [run_program(env, expert, make_program(name, objects), seed=s, switch=switch)
                    for switch in ("success", "time") for s in range(2)]
    assert sum(r.success and all(r.calls_succeeded) for r in results) >= 6, results


def test_program_env_requirements_and_missing_objects():
    env = RGBStackingEnv(object_set="cubes", render_images=False)
    program = make_program("triple-stack", ("red", "blue", "green"))
    with pytest.raises(ValueError, match="terminate_on_success=False"):
        run_program(env, make_teacher("scripted"), program, seed=0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="magenta.*four-objects"):
        env.set_task("stack magenta on red")
    with pytest.raises(ValueError, match="not in this scene"):
        env.reset(seed=0, options={"task": "magenta-on-red"})
