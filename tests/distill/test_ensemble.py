import numpy as np
import pytest
import torch

from de_distill.distill import ExecutorConfig, ExecutorPolicy, MonolithicConfig, MonolithicPolicy
from de_distill.distill.ensemble import ExecutorEnsemble
from de_distill.distill.policy_teacher import StudentTeacher
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.env import STATE_NAMES
from de_distill.teachers import make_teacher


def _batch(b=1):
    cams = ExecutorConfig().cameras
    batch = {f"observation.images.{c}": torch.rand(b, 3, 64, 64) for c in cams}
    return batch | {"observation.state": torch.randn(b, len(STATE_NAMES))}


def _executor(seed: int, grip_logit: float | None = None, **config) -> ExecutorPolicy:
    torch.manual_seed(seed)
    policy = ExecutorPolicy(ExecutorConfig(**config))
    if grip_logit is not None:  # a grip that ignores the input
        with torch.no_grad():
            policy.net.mlp[-1].weight[4] = 0.0
            policy.net.mlp[-1].bias[4] = grip_logit
    return policy.eval()


def test_the_ensemble_acts_with_its_members_mean_velocity_and_close_probability():
    a, b = _executor(0), _executor(1)
    ensemble = ExecutorEnsemble([a, b])
    batch = _batch(3)
    velocity, probability = ensemble.predict(batch)
    (va, pa), (vb, pb) = a.predict(batch), b.predict(batch)
    assert not torch.allclose(va, vb)  # two seeds: two policies
    torch.testing.assert_close(velocity, (va + vb) / 2)
    torch.testing.assert_close(probability, (pa + pb) / 2)
    torch.testing.assert_close(ensemble.select_action(batch)[:, :4], (va + vb) / 2)


@pytest.mark.parametrize("logits,closes", [((3.0, -1.0), True), ((1.0, -3.0), False),
                                           ((3.0, -1.0, -1.0), False)])
def test_a_split_grip_goes_with_the_mean_probability(logits, closes):
    # members disagree; the mean of p = .95 and .27 closes, of .73 and .05 opens - a vote, or
    # the first member alone, gets one of these wrong - and of .95, .27, .27 (.497) opens,
    # where the mean logit (0.33) would close
    members = [_executor(i, logit, grip_sampling=False) for i, logit in enumerate(logits)]
    grip = ExecutorEnsemble(members).select_action(_batch(2))[:, 4]
    assert grip.tolist() == [1.0 if closes else -1.0] * 2


def test_sampled_grips_replay_after_reset():
    ensemble = ExecutorEnsemble([_executor(0, 0.0), _executor(1, 0.0)])
    batch = _batch()
    ensemble.reset()
    grips = [float(ensemble.select_action(batch)[0, 4]) for _ in range(40)]
    assert 10 < grips.count(1.0) < 30
    ensemble.reset()
    assert [float(ensemble.select_action(batch)[0, 4]) for _ in range(40)] == grips


def test_members_must_be_alike():
    with pytest.raises(ValueError, match="two or more checkpoints"):
        ExecutorEnsemble([_executor(0)])
    with pytest.raises(ValueError, match="agree on image_size: it is 64 in the first and 96"):
        ExecutorEnsemble([_executor(0), _executor(1, image_size=96)])
    with pytest.raises(ValueError, match="one kind of policy"):
        ExecutorEnsemble([_executor(0), MonolithicPolicy(MonolithicConfig())])


def test_the_ensemble_teacher_acts_in_the_simulator_as_the_mean_of_its_checkpoints(tmp_path):
    for seed in (0, 1):
        _executor(seed).save_pretrained(tmp_path / f"s{seed}")
    spec = f"ensemble:{tmp_path / 's0'}+{tmp_path / 's1'}"
    teacher = make_teacher(spec)
    alone = [make_teacher(f"checkpoint:{tmp_path / f's{seed}'}") for seed in (0, 1)]
    assert isinstance(teacher, StudentTeacher) and teacher.name == "de_executor_ensemble"
    env = RGBStackingEnv(object_set="cubes", max_steps=20)
    task = StackTask("green", "red")
    obs, _ = env.reset(seed=0, options={"task": task})
    actions = []
    for each in (teacher, *alone):
        each.bind(env)
        each.reset(task)
        actions.append(each.act(obs))
    np.testing.assert_allclose(actions[0][:4], (actions[1][:4] + actions[2][:4]) / 2, atol=1e-6)
    for one in (f"{tmp_path / 's0'}", f"{tmp_path / 's0'}+", f"+{tmp_path / 's0'}"):
        with pytest.raises(ValueError, match="two or more checkpoints and no empty path"):
            make_teacher(f"ensemble:{one}")
    # an ensemble is one executor of a skills: policy (its paths joined by +, not commas)
    skills = make_teacher(f"skills:stack={spec},lift=scripted")
    assert skills.executors["stack"].name == "de_executor_ensemble"
