"""``de-distill eval``: a sweep and everything it writes (results, plots, videos) into one
output directory, held by one run at a time."""

from __future__ import annotations

from pathlib import Path

from de_distill.eval.report import comparison_plot, heatmaps, slug, write_results
from de_distill.eval.sweep import CellResult, SweepConfig, make_env, run_sweep
from de_distill.eval.video import rollout_video
from de_distill.locking import writes_output
from de_distill.sim.tasks import parse_task
from de_distill.teachers import make_teacher


@writes_output("eval", lambda cfg, *_: cfg.out)
def evaluate(cfg: SweepConfig, videos: int) -> list[CellResult]:
    """Run the sweep into ``cfg.out`` (finished cells reused), then write the results table,
    heatmaps, the comparison plot and ``videos`` rollout videos per policy (none for
    programs)."""
    out = Path(cfg.out)
    results = run_sweep(cfg)
    write_results(out, results)
    heatmaps(out, results)
    comparison_plot(out, results)
    if not cfg.program and videos > 0:
        for policy_spec in cfg.policies:
            env = make_env(cfg, cfg.sets[0])
            policy = make_teacher(policy_spec)
            policy.bind(env)
            for pair in cfg.columns[:videos]:
                rollout_video(out / "videos" / f"{slug(policy_spec)}_{pair}.mp4", env, policy,
                              parse_task(pair), seed=cfg.seed)
            env.close()
    return results
