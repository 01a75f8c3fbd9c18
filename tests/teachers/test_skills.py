import pytest
import torch

from de_distill.distill.configuration_executor import ExecutorConfig
from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.eval.sweep import SweepConfig, run_sweep, weights_digest
from de_distill.sim import LiftTask, StackTask
from de_distill.teachers import make_teacher
from de_distill.teachers.skills import parse_skills

IDLE = "plugin:tests.teachers.plugin_teachers:make_idle"


@pytest.mark.parametrize("target,message", [
    ("stack", "'stack' is not SKILL=SPEC"),
    ("fly=scripted", "unknown skill 'fly'; choose from stack, lift"),
    ("lift=scripted,lift=pretrained", "lift is given twice"),
    ("stack=", "'stack=' is not SKILL=SPEC"),
])
def test_bad_skill_specs_are_refused_in_one_line(target, message):
    with pytest.raises(ValueError, match=message):
        parse_skills(target)


def test_each_task_goes_to_its_skills_executor():
    """An idle stacker beside the scripted lifter: lifts succeed, stacks never do."""
    spec = f"skills:stack={IDLE},lift=scripted"
    results = run_sweep(SweepConfig(policies=(spec,), pairs=("lift-red", "red-on-blue"),
                                    episodes=3), progress=False)
    lift, stack = results
    assert lift.pair == "lift-red" and lift.successes >= 2  # the expert's rate, with a margin
    assert stack.successes == 0 and stack.mean_steps == 400  # the idle teacher's whole episode
    teacher = make_teacher(f"skills:stack={IDLE}")
    teacher.reset(StackTask())
    with pytest.raises(ValueError, match="no executor for lift tasks .*add lift=SPEC"):
        teacher.reset(LiftTask("red"))


def test_a_skills_policy_is_re_evaluated_when_one_executor_changes(tmp_path):
    torch.manual_seed(0)
    ExecutorPolicy(ExecutorConfig()).save_pretrained(tmp_path)
    spec = f"skills:stack=checkpoint:{tmp_path},lift=scripted"
    before = weights_digest(spec)
    torch.manual_seed(1)
    ExecutorPolicy(ExecutorConfig()).save_pretrained(tmp_path)
    assert before not in ("", weights_digest(spec))
    assert weights_digest(f"skills:stack={IDLE},lift=scripted") == ""
