"""Train the shipped monolithic red-on-blue teacher and write its model card.

    python bench/pretrain_teacher.py [--episodes 120] [--steps 4000] [--dagger-rounds 0]
        [--eval-episodes 20] [--init-from DIR] [--ship]

Scripted-expert red-on-blue episodes (RGB) on cubes, sets 1-5 and random training objects ->
behaviour cloning of the monolithic network -> closed-loop success per set -> weights and
MODEL_CARD.md in WORK/teacher; ``--ship`` copies them to
de_distill/teachers/weights/monolithic_red_on_blue/. ``--init-from`` continues from an earlier
teacher (e.g. more DAgger rounds) instead of a fresh network.
Prints one JSON object and a one-line summary.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

from de_distill.datasets.collect import CollectConfig, collect
from de_distill.distill.bc import TrainConfig, train
from de_distill.distill.choices import MIXED_PRECISION
from de_distill.distill.evaluation import evaluate
from de_distill.distill.policy_teacher import PRETRAINED_DIR, load_policy
from de_distill.sim.seeds import EVAL_SEED
from de_distill.sim.task import StackTask

SETS = ("cubes", "set1", "set2", "set3", "set4", "set5")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=120)
    parser.add_argument("--steps", type=int, default=4000)
    parser.add_argument("--dagger-rounds", type=int, default=0)
    parser.add_argument("--dagger-episodes", type=int, default=20)
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--eval-every", type=int, default=0,
                        help="steps between checkpoint selections (default: steps / 2)")
    parser.add_argument("--select-sets", default="cubes,set1",
                        help="sets of the quick checks that pick the checkpoint")
    parser.add_argument("--mixed-precision", choices=MIXED_PRECISION, default="no")
    parser.add_argument("--init-from", default="", help="start from this teacher's weights")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--ship", action="store_true", help="replace the shipped teacher")
    parser.add_argument("--work", default="outputs/pretrain_teacher")
    args = parser.parse_args()
    work = Path(args.work)
    start = time.time()
    data = work / "expert_rgb"
    reused = data.exists()
    if not reused:
        collect(CollectConfig(out=str(data), sets=(*SETS, "train"), episodes=args.episodes,
                              successful_only=True, workers=2))
    collect_s = time.time() - start
    run = work / "run"
    shutil.rmtree(run, ignore_errors=True)
    select = tuple(args.select_sets.split(","))
    train(TrainConfig(dataset=str(data), out=str(run), arch="monolithic", steps=args.steps,
                      lr=args.lr, eval_every=args.eval_every or args.steps // 2, eval_episodes=5,
                      eval_sets=select, dagger_rounds=args.dagger_rounds,
                      dagger_episodes=args.dagger_episodes, threads=args.threads,
                      mixed_precision=args.mixed_precision, init_from=args.init_from))
    train_s = time.time() - start - collect_s
    policy = load_policy(run / "best")
    rates = evaluate(policy, SETS, StackTask("red", "blue"), args.eval_episodes, seed=EVAL_SEED)
    teacher = work / "teacher"
    shutil.rmtree(teacher, ignore_errors=True)
    policy.save_pretrained(teacher)
    mean15 = sum(rates[s] for s in SETS[1:]) / 5
    grip = "sampled" if policy.config.grip_sampling else "thresholded"
    start_from = f"from `{args.init_from}`'s weights, " if args.init_from else ""
    collected = (f"data reused from {data}" if reused
                 else f"collect {collect_s / 60:.1f} min")
    card = f"""# Monolithic red-on-blue teacher

The default teacher of de-distill (`--teacher pretrained`): the monolithic network
(`de_monolithic`: a three-block ResNet per RGB camera -> 8-D each, proprioception, MLP -> 5-D
action) behaviour-cloned on scripted-expert episodes. It only knows "stack red on blue".

- **Data:** {args.episodes} successful scripted-expert red-on-blue episodes, RGB 3 x 64x64,
  object sets {', '.join((*SETS, 'train'))} in turn (seeds 0..).
- **Budget:** {start_from}{args.steps} AdamW steps of 256 samples (lr {args.lr:g}, cosine to
  a tenth, {args.mixed_precision} mixed precision), then {args.dagger_rounds} DAgger rounds
  ({args.dagger_episodes} student episodes relabelled by the expert, 1000 more steps each);
  checkpoint picked by 5-episode checks on {', '.join(select)}; {collected}, train
  {train_s / 60:.1f} min on 2 CPU cores.
- **Success, red on blue, grip {grip}** ({args.eval_episodes} episodes per set, seeds
  {EVAL_SEED}+, unseen by training's checkpoint selection):
  {', '.join(f'{s} {rates[s]:.0%}' for s in SETS)}; mean over sets 1-5 {mean15:.0%}.
- **Reproduce:** `python bench/pretrain_teacher.py --episodes {args.episodes} --steps {args.steps}
  --dagger-rounds {args.dagger_rounds} --dagger-episodes {args.dagger_episodes}
  --lr {args.lr:g} --eval-every {args.eval_every or args.steps // 2}
  --select-sets {args.select_sets} --mixed-precision {args.mixed_precision}
  --eval-episodes {args.eval_episodes}{f' --init-from {args.init_from}' if args.init_from else ''}
  --ship`
"""
    (teacher / "MODEL_CARD.md").write_text(card)
    if args.ship:
        shutil.rmtree(PRETRAINED_DIR, ignore_errors=True)
        shutil.copytree(teacher, PRETRAINED_DIR)
    result = {"episodes": args.episodes, "steps": args.steps, "success": rates,
              "mean_sets_1_5": mean15, "collect_s": round(collect_s), "train_s": round(train_s)}
    print(json.dumps(result))
    print(f"pretrained teacher: cubes {rates['cubes']:.0%}, sets 1-5 mean {mean15:.0%}")


if __name__ == "__main__":
    main()
