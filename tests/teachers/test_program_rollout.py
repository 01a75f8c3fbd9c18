import numpy as np
import pytest

from de_distill.dispatcher.programs import make_program
from de_distill.sim import EnvConfig, RGBStackingEnv, StackTask
from de_distill.sim.task import is_stacked
from de_distill.teachers import Teacher, make_teacher
from de_distill.teachers.program_rollout import CallTrace, classify_failure, run_program
from tests.sim.helpers import park_hand, place


def _trace(call, start, grasped=False, stacked=False):
    return CallTrace(call, tuple(start), grasped, stacked)


@pytest.mark.parametrize("traces,standing,held,failure", [
    # every goal stack holds: no failure
    ([_trace(0, [0, 0], 1, 1), _trace(1, [1, 0], 1, 1)], [1, 1], [1, 1], ""),
    # call 1 never touched its object / grasped it and timed out
    ([_trace(0, [0, 0]), _trace(1, [0, 0])], [0, 0], [0, 0], "call 1: never-grasped"),
    ([_trace(0, [0, 0], 1), _trace(1, [0, 0])], [0, 0], [0, 0], "call 1: not-stacked"),
    # call 1's stack formed, then came apart before call 2 began
    ([_trace(0, [0, 0], 1, 1), _trace(1, [0, 0])], [0, 0], [0, 0], "call 1: fell-off"),
    # call 1's stack stood when call 2 began and is down at the end: call 2 knocked it over,
    # whether or not its own stack formed
    ([_trace(0, [0, 0], 1, 1), _trace(1, [1, 0], 1)], [0, 0], [0, 0], "call 2: knocked-over"),
    ([_trace(0, [0, 0], 1, 1), _trace(1, [1, 0], 1, 1)], [0, 1], [0, 1], "call 2: knocked-over"),
    # call 2 put its object on the tower, which did not stay
    ([_trace(0, [0, 0], 1, 1), _trace(1, [1, 0], 1, 1)], [1, 0], [1, 0], "call 2: fell-off"),
    ([_trace(0, [0, 0], 1, 1), _trace(1, [1, 0])], [1, 0], [1, 0], "call 2: never-grasped"),
    # everything stands, but the gripper still touches the last object
    ([_trace(0, [0, 0], 1, 1), _trace(1, [1, 0], 1, 1)], [1, 1], [1, 0], "call 2: not-released"),
    # four-stack: call 3 toppled the two-storey tower under it
    ([_trace(0, [0, 0, 0], 1, 1), _trace(1, [1, 0, 0], 1, 1), _trace(2, [1, 1, 0], 1)],
     [1, 0, 0], [1, 0, 0], "call 3: knocked-over"),
    # a dispatcher with retries: call 1 fell off, was repeated and held, call 2 stood
    ([_trace(0, [0, 0], 1, 1), _trace(0, [0, 0], 1, 1), _trace(1, [1, 0], 1, 1)],
     [1, 1], [1, 1], ""),
    # ... then call 2 knocked the repaired tower over: that, not the repaired fall, is named
    ([_trace(0, [0, 0], 1, 1), _trace(0, [0, 0], 1, 1), _trace(1, [1, 0], 1, 1)],
     [0, 1], [0, 1], "call 2: knocked-over"),
    # call 2 knocked call 1's tower over; call 1's repeat rebuilt it and knocked call 2's
    ([_trace(0, [0, 0], 1, 1), _trace(1, [1, 0], 1, 1), _trace(0, [0, 1], 1, 1)],
     [1, 0], [1, 0], "call 1: knocked-over"),
    # ... or did not rebuild it: the knock-over is named, not the failed repair
    ([_trace(0, [0, 0], 1, 1), _trace(1, [1, 0], 1, 1), _trace(0, [0, 1], 1)],
     [0, 1], [0, 1], "call 2: knocked-over"),
    # call 1 fell off, and again when repeated; call 2 then built its own stack
    ([_trace(0, [0, 0], 1, 1), _trace(0, [0, 0], 1, 1), _trace(1, [0, 0], 1, 1)],
     [0, 1], [0, 1], "call 1: fell-off"),
])
def test_failure_classes_hand_made(traces, standing, held, failure):
    assert classify_failure(traces, tuple(map(bool, standing)),
                            tuple(map(bool, held))) == failure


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


class _Knocker(_Teleporter):
    """Stacks each call's objects by hand, but from the second call on first pushes the
    earlier call's top object off its tower, onto the floor far aside."""

    name = "knocker"

    def reset(self, task: StackTask) -> None:
        env = self._env
        if self._earlier is not None:
            place(env, self._earlier, (0.5, -0.12, 0.08))
        super().reset(task)
        self._earlier = task.top

    def bind(self, env: RGBStackingEnv) -> None:
        super().bind(env)
        self._earlier = None


class _SecondTry(_Teleporter):
    """Idle on its first turn, then stacks by hand: an executor whose first try fails."""

    name = "second-try"

    def bind(self, env: RGBStackingEnv) -> None:
        super().bind(env)
        self._turns = 0

    def reset(self, task: StackTask) -> None:
        self._turns += 1
        if self._turns > 1:
            super().reset(task)


class _KnockOnce(_Knocker):
    """Like :class:`_Knocker`, but knocks the earlier tower over on its second turn only."""

    name = "knock-once"

    def reset(self, task: StackTask) -> None:
        if self._earlier is not None and self._knocked:
            self._earlier = None
        self._knocked = self._earlier is not None
        super().reset(task)

    def bind(self, env: RGBStackingEnv) -> None:
        super().bind(env)
        self._knocked = False


def _program_env(condition: str, max_steps: int = 600) -> RGBStackingEnv:
    return RGBStackingEnv(object_set="cubes", condition=condition, render_images=False,
                          terminate_on_success=False, max_steps=max_steps)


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
        assert result.failure == ("" if success else "call 1: never-grasped")
    knocker = _Knocker()
    knocker.bind(env)
    result = run_program(env, knocker, program, seed=0, switch=switch)
    assert not result.success and result.failure == "call 2: knocked-over"


@pytest.mark.parametrize("switch", ["success", "time"])
def test_a_dispatcher_with_retries_repeats_what_does_not_stand(switch):
    """``retries``: a call whose stack does not stand when its turn ends runs again, and so
    does an earlier call whose tower a later one knocked over; without them both fail."""
    program = make_program("two-towers", ("red", "blue", "green", "magenta"))
    env = _program_env("four-objects", max_steps=1200)
    call_turn = 300 if switch == "time" else HOLD_STEPS  # a successful turn, not the last call
    cases = ((_SecondTry, "call 1: never-grasped", 300 + call_turn + HOLD_STEPS),
             (_KnockOnce, "call 2: knocked-over", call_turn + HOLD_STEPS + call_turn))
    for policy, failure, steps in cases:
        without = policy()
        without.bind(env)
        failed = run_program(env, without, program, seed=0, switch=switch)
        assert not failed.success and failed.failure == failure
        retrying = policy()
        retrying.bind(env)
        result = run_program(env, retrying, program, seed=0, switch=switch, retries=1)
        assert result.success and result.failure == "" and result.steps == steps
    idle = _Idle()
    idle.bind(env)
    result = run_program(env, idle, program, seed=0, switch=switch, retries=1)
    assert not result.success and result.steps == 900  # one repeat, then call 2, both idle
    assert result.failure == "call 1: never-grasped"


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


def test_handovers_are_recorded_only_while_earlier_stacks_stand():
    """``record``: the physics at the asked steps into each later call, a state the
    environment continues from, kept only while every earlier stack stands."""
    env = _program_env("none")
    program = make_program("triple-stack", ("red", "blue", "green"))
    teleporter = _Teleporter()
    teleporter.bind(env)
    result = run_program(env, teleporter, program, seed=0, record=(0, 5, 50))
    assert [(h.call, h.steps_in) for h in result.handovers] == [(1, 0), (1, 5)]  # ends at 20
    again = _program_env("none")
    again.reset(seed=0, options={"start_state": result.handovers[1].physics})
    assert is_stacked(again.scene, StackTask("red", "blue"), ignore_robot=True)
    assert is_stacked(again.scene, StackTask("green", "red"), ignore_robot=True)
    first = run_program(env, teleporter, program, seed=0, record=(0, 5), record_calls=(0,))
    assert [(h.call, h.steps_in) for h in first.handovers] == [(0, 0), (0, 5)]
    both = run_program(env, teleporter, program, seed=0, record=(5,), record_calls=(0, 1))
    assert [(h.call, h.steps_in) for h in both.handovers] == [(0, 5), (1, 5)]
    knocker = _Knocker()
    knocker.bind(env)
    assert run_program(env, knocker, program, seed=0, record=(5, 10)).handovers == ()
