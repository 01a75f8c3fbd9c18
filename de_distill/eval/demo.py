"""``make demo``: the whole hindsight transfer on a small embedded default.

pretrained monolithic teacher -> collect its red-on-blue episodes -> render them through the
dispatcher -> behaviour-clone the D/E executor -> evaluate teacher and student on all six
colour pairs -> report (markdown, heatmaps, comparison plot, a video).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.recording import is_dataset, read_metadata
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.distill.bc import TrainConfig, train
from de_distill.eval.report import comparison_plot, heatmaps, markdown_table, write_results
from de_distill.eval.sweep import SweepConfig, make_env, run_sweep
from de_distill.eval.video import rollout_video
from de_distill.locking import writes_output
from de_distill.sim.task import ALL_PAIRS, StackTask
from de_distill.teachers import make_teacher


@dataclass
class DemoConfig:
    """The embedded default: small enough for 2 CPU cores."""

    out: str = "outputs/demo"
    """Working and report directory."""
    teacher: str = "pretrained"
    """Teacher spec (the shipped monolithic red-on-blue policy)."""
    collect_sets: tuple[str, ...] = ("cubes", "set1", "set2", "set3", "set4", "set5", "train")
    """Object sets of the teacher's episodes (varied shapes: students of 160 cube-only
    episodes never learnt when to let go, 0-10% even on red-on-blue)."""
    sets: tuple[str, ...] = ("cubes",)
    """Object sets of the evaluation."""
    episodes: int = 200
    """Teacher episodes to keep (successful ones)."""
    steps: int = 4000
    """Behaviour-cloning steps of the executor."""
    batch_size: int = 128
    """Behaviour-cloning batch size."""
    eval_episodes: int = 10
    """Episodes per (policy, set, pair) cell."""
    max_steps: int = 0
    """Time limit of every closed-loop episode after collection (training's checks, the
    sweep, the video); 0: the environment's."""
    workers: int = 2
    """Processes for collection and evaluation."""


def _check_reusable(episodes: Path, cfg: DemoConfig) -> None:
    """A finished stage is reused only if it was made with this configuration."""
    made = read_metadata(episodes)
    mine = {"teacher": cfg.teacher, "sets": list(cfg.collect_sets), "episodes": cfg.episodes}
    theirs = {"teacher": made.get("teacher"), "sets": made.get("sets"),
              "episodes": len(made.get("episodes", []))}
    if mine != theirs:
        diff = ", ".join(f"{k} {theirs[k]} (now {mine[k]})" for k in mine if mine[k] != theirs[k])
        raise ValueError(f"{episodes.parent} holds a demo made with other settings: {diff}; "
                         "delete it or pass --out NEW_DIR")


@writes_output("demo", lambda cfg: cfg.out)
def run_demo(cfg: DemoConfig) -> str:
    """Run every stage (finished stages are reused) and return the comparison table."""
    out = Path(cfg.out)
    start = time.time()
    stamps: list[str] = []

    def stamp(name: str) -> None:
        stamps.append(f"- {name}: {time.time() - start:.0f} s")
        print(f"[demo] {name} done after {time.time() - start:.0f} s", flush=True)

    make_teacher(cfg.teacher)  # fail early on a missing teacher
    episodes = out / "teacher_episodes"
    if is_dataset(episodes):
        _check_reusable(episodes, cfg)
    else:
        collect(CollectConfig(out=str(episodes), teacher=cfg.teacher, sets=cfg.collect_sets,
                              episodes=cfg.episodes, successful_only=True, workers=cfg.workers,
                              resume=True))
    stamp("collect")
    views = out / "teacher_views"
    if not is_dataset(views):
        render_dataset(RenderConfig(input=str(episodes), out=str(views), backend="sim"))
    stamp("render")
    run = out / "student"
    # An interrupted run resumes (best/ appears mid-run); a finished one returns at once.
    train(TrainConfig(dataset=str(views), out=str(run), steps=cfg.steps,
                      batch_size=cfg.batch_size, eval_every=cfg.steps // 2,
                      eval_episodes=cfg.eval_episodes, eval_sets=cfg.sets,
                      eval_max_steps=cfg.max_steps or TrainConfig.eval_max_steps,
                      resume=(run / "last").exists()))
    stamp("train")
    student = f"checkpoint:{run / 'best'}"
    sweep = SweepConfig(policies=(cfg.teacher, student), sets=cfg.sets,
                        pairs=tuple(p.name for p in ALL_PAIRS), episodes=cfg.eval_episodes,
                        workers=cfg.workers, max_steps=cfg.max_steps, out=str(out / "eval"))
    results = run_sweep(sweep)
    stamp("eval")
    write_results(out, results)
    pictures = heatmaps(out, results) + [comparison_plot(out, results)]
    env = make_env(sweep, cfg.sets[0])
    policy = make_teacher(student)
    policy.bind(env)
    video, _ = rollout_video(out / "student_green-on-red.mp4", env, policy,
                             StackTask("green", "red"), seed=0)
    table = markdown_table(results)
    unseen = [p.name for p in ALL_PAIRS if p.name != "red-on-blue"]
    lines = ["# de-distill demo", "", f"Teacher `{cfg.teacher}` (knows only red on blue) -> "
             f"{cfg.episodes} episodes on {', '.join(cfg.collect_sets)} -> D/E executor, "
             f"{cfg.steps} BC steps. {cfg.eval_episodes} episodes per cell.", "", table, ""]
    for policy_spec in (cfg.teacher, student):
        rates = [c.rate for c in results if c.policy == policy_spec and c.pair in unseen]
        lines.append(f"- `{policy_spec}`: mean over the five unseen pairs "
                     f"{sum(rates) / len(rates):.0%}")
    lines += ["", "Timings (cumulative):", *stamps, "",
              *[f"![{p.stem}]({p.name})" for p in pictures], f"Video: [{video.name}]({video.name})"]
    (out / "report.md").write_text("\n".join(lines) + "\n")
    return table
