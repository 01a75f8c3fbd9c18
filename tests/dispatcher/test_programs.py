import pytest

from de_distill.dispatcher import ExecutorCall
from de_distill.dispatcher.programs import ProgramCursor, make_program
from de_distill.eval.programs import run_program
from de_distill.sim import RGBStackingEnv
from de_distill.teachers import make_teacher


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


@pytest.mark.parametrize("name,objects,condition", [
    ("triple-stack", ("red", "blue", "green"), "none"),
    ("two-towers", ("red", "blue", "green", "magenta"), "four-objects"),
])
@pytest.mark.parametrize("switch", ["success", "time"])
def test_programs_run_with_the_scripted_executor(name, objects, condition, switch):
    env = RGBStackingEnv(object_set="cubes", condition=condition, render_images=False,
                         terminate_on_success=False, max_steps=600)
    expert = make_teacher("scripted")
    expert.bind(env)
    results = [run_program(env, expert, make_program(name, objects), seed=s, switch=switch)
               for s in range(2)]
    assert all(r.success and all(r.calls_succeeded) for r in results)
    if switch == "time":  # the first call runs its whole time limit
        assert all(r.steps > 300 for r in results)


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
