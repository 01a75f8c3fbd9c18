import numpy as np
import pytest

from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.lift import LIFT_HEIGHT, LiftTask, is_lifted
from de_distill.sim.tasks import parse_task
from de_distill.teachers import ExpertConfig, ScriptedExpert
from de_distill.teachers.rollout import run_episode
from tests.sim.helpers import park_hand, place, settle


@pytest.mark.parametrize("spec", ["lift-green", "lift green", "Lift the green object",
                                  ("green",), LiftTask("green")])
def test_lift_tasks_parse_from_every_spelling(spec):
    task = parse_task(spec)
    assert task == LiftTask("green") and task.name == "lift-green"
    assert task.text == "lift green" and task.objects == ("green",)
    assert task.distractors == ("red", "blue")


def test_parse_task_keeps_stacks_and_names_both_forms_when_it_fails():
    assert parse_task("stack red on blue") == parse_task(("red", "blue")) == StackTask()
    with pytest.raises(ValueError, match="'TOP-on-BOTTOM'.*'lift-OBJECT'"):
        parse_task("push red")
    with pytest.raises(ValueError, match="unknown colour 'purple'"):
        parse_task("lift-purple")


def test_lifted_needs_the_grasp_and_the_height():
    env = RGBStackingEnv(render_images=False)
    _, info = env.reset(seed=0, options={"task": "lift-red"})
    assert info["pair"] == "lift-red" and info["task"] == "lift red"
    assert not info["lifted"] and not info["stacked"] and not info["success"]
    rest = env.rest_height
    assert rest == pytest.approx(env.scene.object_pos("red")[2])
    assert not is_lifted(env.scene, LiftTask("red"), rest)
    # Raised well above its rest but not held (on top of a tower): no lift.
    place(env, "blue", (0.6, 0.0, 0.0748))
    place(env, "green", (0.6, 0.0, 0.1252))
    place(env, "red", (0.6, 0.0, 0.1756))
    park_hand(env)
    settle(env)
    assert env.scene.object_pos("red")[2] - rest > LIFT_HEIGHT
    assert not is_lifted(env.scene, LiftTask("red"), rest)


def _lift_rate(config: ExpertConfig, episodes: int = 3) -> tuple[float, list[dict]]:
    env = RGBStackingEnv(render_images=False)
    expert = ScriptedExpert(config)
    expert.bind(env)
    results, finals = [], []
    for i in range(episodes):
        for colour in ("red", "green", "blue"):
            results.append(run_episode(env, expert, seed=100 + i, task=LiftTask(colour)))
            finals.append({"raised": env.scene.object_pos(colour)[2] - env.rest_height,
                           "held": env.scene.grasped_object() == colour})
    return sum(r.success for r in results) / len(results), finals


def test_scripted_expert_lifts_each_colour_and_success_means_held_high():
    rate, finals = _lift_rate(ExpertConfig())
    assert rate >= 0.75  # a rate over 9 episodes with a margin, not one episode
    assert all(f["held"] and f["raised"] >= LIFT_HEIGHT for f in finals if f["held"])
    # Held lower than the criterion's height, the same expert never succeeds.
    low, finals = _lift_rate(ExpertConfig(lift_clearance=LIFT_HEIGHT - 0.02))
    assert low == 0.0 and sum(f["held"] for f in finals) >= 6


def test_set_task_to_a_lift_measures_from_where_the_object_is_then():
    env = RGBStackingEnv(render_images=False, terminate_on_success=False)
    env.reset(seed=1, options={"task": "red-on-blue"})
    assert env.rest_height == 0.0
    place(env, "blue", (0.6, 0.0, 0.0748))
    place(env, "green", (0.6, 0.0, 0.1252))
    park_hand(env)
    settle(env)
    env.set_task("lift-green")
    assert env.rest_height == pytest.approx(env.scene.object_pos("green")[2])
    _, reward, *_, info = env.step(np.zeros(5))
    assert info["pair"] == "lift-green" and 0.0 <= reward <= 1.0
    assert set(info["stages"]) == {"reach_grasp", "lift", "hold"}


def test_single_object_scene_of_a_lift_holds_only_its_object():
    env = RGBStackingEnv(render_images=False, condition="single-object")
    env.reset(seed=0, options={"task": "lift-blue"})
    assert env.scene.object_names == ("blue",)
