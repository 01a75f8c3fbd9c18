"""Lift through the whole pipeline: collected, rendered for one object, trained, evaluated."""

import numpy as np
import pytest
import torch

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.reading import open_dataset
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.distill.bc import TrainConfig, train
from de_distill.distill.policy_teacher import StudentTeacher, load_policy
from de_distill.eval.sweep import SweepConfig, run_sweep
from de_distill.sim import LiftTask


@pytest.fixture(scope="module")
def lift_views(tmp_path_factory):
    root = tmp_path_factory.mktemp("lift")
    rgb = collect(CollectConfig(out=str(root / "rgb"), task="lift-red", episodes=2,
                                use_videos=False), progress=False)
    return rgb, render_dataset(RenderConfig(input=str(rgb), out=str(root / "views")),
                               progress=False)


def test_lift_episodes_are_recorded_and_rendered_for_the_one_object_they_name(lift_views):
    rgb, views = lift_views
    assert set(open_dataset(rgb).meta.tasks.index) == {"lift red"}
    dataset = open_dataset(views)
    assert set(dataset.meta.tasks.index) == {"lift red"}
    frames = torch.stack([dataset[i]["observation.images.front_left"]
                          for i in range(0, len(dataset), 7)])
    # Channel 0 is the red object's mask, channel 1 (a stack's bottom object) stays empty.
    assert frames[:, 0].amax() > 0 and frames[:, 1].amax() == 0
    assert frames[:, 2].amax() > 0  # the edges


def test_a_lift_executor_knows_its_task_and_is_evaluated_on_other_lifts(lift_views, tmp_path):
    _, views = lift_views
    run = train(TrainConfig(dataset=str(views), out=str(tmp_path / "run"), steps=5,
                            batch_size=8, eval_every=0, final_eval=False), progress=False)
    policy = load_policy(run / "last")
    assert policy.config.trained_task == "lift red"
    assert StudentTeacher(policy).trained_task == LiftTask("red")
    cell = run_sweep(SweepConfig(policies=(f"checkpoint:{run / 'last'}",), pairs=("lift-blue",),
                                 episodes=1, max_steps=15), progress=False)[0]
    assert cell.pair == "lift-blue" and cell.mean_steps == 15
    assert np.isfinite(cell.mean_return)
