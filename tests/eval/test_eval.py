import json
import math
from dataclasses import replace

import pytest
import torch

from de_distill.cli import main
from de_distill.dispatcher.programs import PROGRAM_OBJECTS, PROGRAM_STEPS, make_program
from de_distill.distill.configuration_executor import ExecutorConfig
from de_distill.distill.modeling_executor import ExecutorPolicy
from de_distill.eval.stats import wilson_interval
from de_distill.eval.sweep import (
    SweepConfig,
    cell_path,
    make_env,
    run_sweep,
    weights_digest,
)
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.objects import RGBA
from de_distill.sim.seeds import EVAL_SEED
from de_distill.teachers import Teacher, make_teacher
from de_distill.teachers.program_rollout import run_program
from de_distill.teachers.rollout import PolicyError, run_episode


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


def test_tiny_eval_writes_every_output(tmp_path, capsys):
    out = tmp_path / "eval"
    code = main(["eval", "--policy", "scripted", "--policy",
                 "plugin:tests.teachers.plugin_teachers:make_idle", "--sets", "cubes",
                 "--pairs", "red-on-blue,green-on-red", "--episodes", "2", "--out", str(out)])
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    assert len(results) == 4 and {r["pair"] for r in results} == {"red-on-blue", "green-on-red"}
    assert all(r["episodes"] == 2 and r["ci_low"] <= r["rate"] <= r["ci_high"] for r in results)
    idle = [r for r in results if "idle" in r["policy"]]
    assert all(r["successes"] == 0 for r in idle)
    assert (out / "results.csv").read_text().count("\n") == 5
    for name in ("heatmap_scripted.png", "comparison.png", "table.md"):
        assert (out / name).stat().st_size > 0
    videos = list((out / "videos").glob("*.mp4"))
    assert len(videos) == 2
    assert "| scripted | cubes |" in capsys.readouterr().out


def test_lift_tasks_sweep_beside_pairs(tmp_path, capsys):
    """`--pairs` takes lifts beside pairs; each lift cell is the expert lifting that object."""
    out = tmp_path / "eval"
    assert main(["eval", "--policy", "scripted", "--pairs", "lift-green,red-on-blue,lift-blue",
                 "--episodes", "3", "--videos", "0", "--out", str(out)]) == 0
    results = {r["pair"]: r for r in json.loads((out / "results.json").read_text())}
    assert list(results) == ["lift-green", "red-on-blue", "lift-blue"]
    lifts = [results[p] for p in ("lift-green", "lift-blue")]
    assert sum(r["successes"] for r in lifts) >= 4  # 6 episodes, a margin below the expert's
    assert all(r["mean_steps"] < 200 for r in lifts)  # lifts end on success, well before 400
    assert (out / "heatmap_scripted.png").stat().st_size > 0
    assert "lift-green" in capsys.readouterr().out


def test_resume_skips_finished_cells_and_seeds_repeat(tmp_path):
    cfg = SweepConfig(sets=("cubes",), pairs=("red-on-blue", "blue-on-green"), episodes=2,
                      out=str(tmp_path))
    first = run_sweep(cfg, progress=False)
    marker = cell_path(tmp_path, "scripted", "cubes", "red-on-blue")
    cached = json.loads(marker.read_text())
    cached["mean_steps"] = -1.0  # a finished cell is read back, not recomputed
    marker.write_text(json.dumps(cached))
    again = run_sweep(cfg, progress=False)
    assert again[0].mean_steps == -1.0 and again[1].to_dict() == first[1].to_dict()
    fresh = run_sweep(SweepConfig(sets=("cubes",), pairs=("red-on-blue",), episodes=2),
                      progress=False)
    assert fresh[0].to_dict() == first[0].to_dict()  # identical seeds, identical results
    other = run_sweep(SweepConfig(sets=("cubes",), pairs=("red-on-blue",), episodes=2,
                                  seed=cfg.seed + 7, out=str(tmp_path)), progress=False)
    assert other[0].seed == cfg.seed + 7 and other[0].mean_steps > 0  # not the seed's cache


def test_cached_cells_are_redone_when_the_checkpoint_changes(tmp_path):
    ckpt = tmp_path / "ckpt"
    torch.manual_seed(0)
    ExecutorPolicy(ExecutorConfig()).save_pretrained(ckpt)
    spec = f"checkpoint:{ckpt}"
    cfg = SweepConfig(policies=(spec,), sets=("cubes",), pairs=("red-on-blue",), episodes=1,
                      max_steps=30, out=str(tmp_path / "eval"))
    first = run_sweep(cfg, progress=False)[0]
    assert first.weights == weights_digest(spec) != ""
    marker = cell_path(tmp_path / "eval", spec, "cubes", "red-on-blue")
    cached = json.loads(marker.read_text())
    marker.write_text(json.dumps(cached | {"mean_steps": -1.0}))
    assert run_sweep(cfg, progress=False)[0].mean_steps == -1.0  # same weights: cached
    torch.manual_seed(1)
    ExecutorPolicy(ExecutorConfig()).save_pretrained(ckpt)  # re-trained in place
    again = run_sweep(cfg, progress=False)[0]
    assert again.mean_steps > 0 and again.weights not in ("", first.weights)


def test_eval_of_a_checkpoint_prints_only_its_report(tmp_path, capfd):
    """LeRobot prints a line for every policy it loads; eval loads one per cell."""
    ckpt = tmp_path / "ckpt"
    ExecutorPolicy(ExecutorConfig()).save_pretrained(ckpt)
    assert main(["eval", "--policy", f"checkpoint:{ckpt}", "--sets", "cubes", "--pairs",
                 "red-on-blue,red-on-green", "--episodes", "1", "--max-steps", "20",
                 "--videos", "0", "--out", str(tmp_path / "eval")]) == 0
    lines = capfd.readouterr().out.strip().splitlines()
    assert lines[0].startswith("success per set and pair") and lines[-1].startswith("| cubes |")


def test_max_steps_limits_every_episode_and_keys_the_cache(tmp_path):
    """A sweep's time limit cuts every episode (a program's: every call), is recorded in the
    cell, and a cell measured with another limit is not reused."""
    cfg = SweepConfig(sets=("cubes",), pairs=("red-on-blue",), episodes=2, out=str(tmp_path))
    full = run_sweep(cfg, progress=False)[0]
    assert full.max_steps == 0 and full.mean_steps > 30  # the expert needs longer than that
    cut = run_sweep(SweepConfig(sets=("cubes",), pairs=("red-on-blue",), episodes=2,
                                max_steps=30, out=str(tmp_path)), progress=False)[0]
    assert cut.max_steps == 30 and cut.mean_steps == 30 and cut.successes == 0
    assert run_sweep(cfg, progress=False)[0].to_dict() == full.to_dict()
    program = run_sweep(SweepConfig(sets=("cubes",), program="triple-stack", episodes=1,
                                    max_steps=20), progress=False)[0]
    assert program.mean_steps == 2 * 20 and program.successes == 0
    with pytest.raises(ValueError, match="--max-steps -1"):
        SweepConfig(max_steps=-1).validate()


def test_retries_lengthen_program_episodes_and_key_the_cache(tmp_path):
    """A program's retries give its dispatcher more turns (here each ends unfinished: 20 steps
    are too few for the expert), are recorded in the cell, and key the cache."""
    cfg = SweepConfig(sets=("cubes",), program="triple-stack", episodes=1, max_steps=20,
                      out=str(tmp_path))
    plain = run_sweep(cfg, progress=False)[0]
    assert plain.retries == 0 and plain.mean_steps == 2 * 20
    retried = run_sweep(replace(cfg, retries=2), progress=False)[0]
    assert retried.retries == 2 and retried.mean_steps == 4 * 20 and retried.successes == 0
    assert make_env(replace(cfg, retries=2), "cubes").config.max_steps == 2 * 3 * 20
    assert [*retried.failures.values()] == [1] and [*retried.failures][0].startswith("call 1:")
    with pytest.raises(ValueError, match="--retries -1"):
        SweepConfig(program="triple-stack", retries=-1).validate()
    with pytest.raises(ValueError, match="give --program"):
        SweepConfig(retries=1).validate()


@pytest.mark.parametrize("program,switch", [("two-towers", "time"), ("triple-stack", "time"),
                                            ("four-stack", "success")])
def test_programs_evaluate(program, switch, tmp_path):
    """A program cell is the program run with the sweep's seed, objects and switch rule, its
    failures counted by cause."""
    results = run_sweep(SweepConfig(sets=("cubes",), program=program, switch=switch,
                                    episodes=1, out=str(tmp_path)), progress=False)
    assert [r.pair for r in results] == [program] and results[0].episodes == 1
    assert results[0].switch == switch
    calls = make_program(program, PROGRAM_OBJECTS[program]).calls
    env = RGBStackingEnv(object_set="cubes", render_images=False, terminate_on_success=False,
                         condition="none" if program == "triple-stack" else "four-objects",
                         max_steps=len(calls) * PROGRAM_STEPS)
    expert = make_teacher("scripted")
    expert.bind(env)
    direct = run_program(env, expert, make_program(program, PROGRAM_OBJECTS[program]),
                         seed=EVAL_SEED, switch=switch, time_limit=PROGRAM_STEPS)
    assert results[0].successes == int(direct.success)
    assert results[0].failures == ({direct.failure: 1} if direct.failure else {})
    assert results[0].mean_steps == direct.steps
    if switch == "time":
        assert direct.steps > PROGRAM_STEPS  # the first call ran its limit


def test_condition_cells(tmp_path):
    """A condition's cell runs its episodes in the condition's scene, same seeds."""
    cfg = SweepConfig(sets=("cubes",), pairs=("green-on-blue",), episodes=2, condition="recolor")
    results = run_sweep(cfg, progress=False)
    assert results[0].condition == "recolor" and results[0].episodes == 2
    env = RGBStackingEnv(object_set="cubes", condition="recolor", render_images=False)
    expert = make_teacher("scripted")
    expert.bind(env)
    direct = [run_episode(env, expert, seed=EVAL_SEED + i, task=StackTask("green", "blue"))
              for i in range(2)]
    assert results[0].successes == sum(r.success for r in direct)
    assert results[0].mean_steps == sum(r.steps for r in direct) / 2
    cell_env = make_env(cfg, "cubes", render_images=False)
    cell_env.reset(seed=EVAL_SEED, options={"task": StackTask("green", "blue")})
    scene = cell_env.scene  # the distractor (red) wears the recolour; the pair keeps its colours
    assert tuple(scene.model.geom_rgba[scene.object_geom["red"]]) == pytest.approx(RGBA["yellow"])
    assert tuple(scene.model.geom_rgba[scene.object_geom["blue"]]) == pytest.approx(RGBA["blue"])


@pytest.mark.parametrize("argv,flag", [
    (["eval", "--sets", "cubes,set7"], "--sets"),
    (["eval", "--pairs", "red-on-red"], "--pairs"),
    (["eval", "--pairs", "lift-purple"], "--pairs"),
    (["eval", "--episodes", "0"], "--episodes"),
    (["eval", "--max-steps", "0"], "--max-steps"),
    (["eval", "--workers", "x"], "--workers"),
    (["eval", "--condition", "fog"], "--condition"),
    (["eval", "--program", "pyramid"], "--program"),
    (["eval", "--program", "triple-stack", "--switch", "never"], "--switch"),
    (["eval", "--program", "triple-stack", "--retries", "-1"], "--retries"),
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


def test_weights_digest_follows_the_config_as_loaded_not_its_bytes(tmp_path):
    ExecutorPolicy(ExecutorConfig(grip_sampling=True)).save_pretrained(tmp_path / "ckpt")
    spec = f"checkpoint:{tmp_path / 'ckpt'}"
    explicit = weights_digest(spec)
    config_file = tmp_path / "ckpt" / "config.json"
    config = json.loads(config_file.read_text())
    config_file.write_text(json.dumps({k: v for k, v in config.items() if k != "grip_sampling"}))
    assert weights_digest(spec) == explicit  # an older file: the field takes its default
    config_file.write_text(json.dumps(config | {"grip_sampling": False}))
    assert weights_digest(spec) != explicit  # same weights, different behaviour


def test_an_ensembles_digest_follows_every_member(tmp_path):
    for name in ("a", "b"):
        ExecutorPolicy(ExecutorConfig()).save_pretrained(tmp_path / name)
    spec = f"ensemble:{tmp_path / 'a'}+{tmp_path / 'b'}"
    before = weights_digest(spec)
    assert before not in ("", weights_digest(f"checkpoint:{tmp_path / 'a'}"))
    ExecutorPolicy(ExecutorConfig()).save_pretrained(tmp_path / "b")  # b trained again
    assert weights_digest(spec) != before
