import pytest

from de_distill.dispatcher import ExecutorCall
from de_distill.dispatcher.programs import ProgramCursor, make_program, program_calls


def test_programs_call_the_stack_executor_in_sequence():
    towers = make_program("two-towers", ("red", "blue", "green", "magenta"))
    assert towers.calls == (ExecutorCall("stack", ("red", "blue")),
                            ExecutorCall("stack", ("green", "magenta")))
    triple = make_program("triple-stack", ("red", "blue", "green"))
    assert triple.calls[1] == ExecutorCall("stack", ("green", "red"))
    assert triple.goal == (("red", "blue"), ("green", "red"))
    four = make_program("four-stack", ("red", "blue", "green", "magenta"))
    assert four.goal == (("red", "blue"), ("green", "red"), ("magenta", "green"))
    assert (four.objects, triple.objects, towers.objects) == (4, 3, 4)
    assert [program_calls(n) for n in ("two-towers", "triple-stack", "four-stack")] == [2, 2, 3]


@pytest.mark.parametrize("name,objects,message", [
    ("pyramid", ("red", "blue", "green"), "choose from two-towers, triple-stack, four-stack"),
    ("four-stack", ("red", "blue", "green"), "takes 4 different objects"),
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


def test_cursor_with_retries_repeats_the_first_stack_that_does_not_stand():
    program = make_program("two-towers", ("red", "blue", "green", "magenta"))
    cursor = ProgramCursor(program, "time", time_limit=2, retries=2)
    assert cursor.max_turns == 6  # two calls, and each retry may run both again
    assert not cursor.update(True, (False, False))
    assert cursor.update(True, (False, False)) and cursor.index == 0  # fell off: again
    cursor.update(False, (True, False))
    assert cursor.update(False, (True, False)) and cursor.index == 1
    assert cursor.update(True, (False, True)) and cursor.index == 0  # the last call knocked it
    cursor.update(False, (True, True))
    assert not cursor.update(False, (True, True)) and cursor.finished  # nothing left to build
    spent = ProgramCursor(program, "success", time_limit=5, retries=1)
    assert spent.update(True, (True, False)) and spent.index == 1
    assert spent.update(True, (False, True)) and spent.index == 0 and spent.repeats == 1
    assert spent.update(True, (True, False)) and spent.index == 1  # the repeat broke call 2's
    assert not spent.update(True, (False, True)) and spent.finished  # no retries left
    assert not spent.update(True, (True, True))  # a finished program stays finished
    with pytest.raises(ValueError, match="needs standing"):
        ProgramCursor(program, "time", time_limit=1, retries=1).update(False)
    with pytest.raises(ValueError, match="retries -1"):
        ProgramCursor(program, retries=-1)
