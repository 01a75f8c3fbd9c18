import json
import math

import pytest

from de_distill.cli import main
from de_distill.eval.rollout import PolicyError, run_episode
from de_distill.eval.stats import wilson_interval
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.teachers import Teacher


@pytest.mark.parametrize("k,n,low,high", [(8, 10, 0.4902, 0.9433), (0, 10, 0.0, 0.2775),
                                          (10, 10, 0.7225, 1.0), (50, 100, 0.4038, 0.5962)])
def test_wilson_interval_against_hand_computed_values(k, n, low, high):
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=1e-4) and hi == pytest.approx(high, abs=1e-4)
    p = k / n
    assert lo <= p <= hi and not math.isnan(lo)


class _NaNPolicy(Teacher):
    name = "nan-policy"

    def reset(self, task):
        pass

    def act(self, observation):
        return [0.0, float("nan"), 0.0, 0.0, 0.0]


def test_bad_policy_output_names_policy_and_step():
    env = RGBStackingEnv(object_set="cubes", render_images=False)
    with pytest.raises(PolicyError, match="'nan-policy'.*step 0"):
        run_episode(env, _NaNPolicy(), seed=0, task=StackTask())


def test_cli_eval_writes_results(tmp_path, capsys):
    code = main(["eval", "--policy", "scripted", "--sets", "cubes", "--pairs",
                 "red-on-blue,green-on-red", "--episodes", "2", "--out", str(tmp_path)])
    assert code == 0
    results = json.loads((tmp_path / "results.json").read_text())
    assert {r["pair"] for r in results} == {"red-on-blue", "green-on-red"}
    assert all(r["episodes"] == 2 and 0 <= r["rate"] <= 1 for r in results)
    assert "| cubes |" in capsys.readouterr().out


@pytest.mark.parametrize("argv,flag", [
    (["eval", "--sets", "cubes,set7"], "--sets"),
    (["eval", "--pairs", "red-on-red"], "--pairs"),
    (["eval", "--episodes", "0"], "--episodes"),
    (["eval", "--workers", "x"], "--workers"),
])
def test_cli_bad_flags_exit_2_naming_the_flag(argv, flag, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert flag in capsys.readouterr().err


def test_cli_unknown_policy(capsys, tmp_path):
    assert main(["eval", "--policy", "nope", "--episodes", "1", "--out", str(tmp_path)]) == 2
    assert "unknown teacher 'nope'" in capsys.readouterr().err
    assert not (tmp_path / "results.json").exists()
