"""The ``de-distill`` command's flags: every command, its options, their types and help.

Longer than the other modules on purpose: one flat list of every flag, in the order
``--help`` shows them, so that each flag is one line to find."""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import NoReturn

from de_distill.datasets.recording import VIDEO_CODECS
from de_distill.dispatcher import SEGMENTERS
from de_distill.dispatcher.filters import AUTO_EDGES, EDGE_METHODS
from de_distill.dispatcher.programs import PROGRAM_STEPS, PROGRAMS, SWITCH_RULES, check_program
from de_distill.dispatcher.representations import REPRESENTATIONS
from de_distill.distill.choices import (
    ARCHITECTURE_NAMES,
    CELL_SAMPLINGS,
    CELL_WEIGHTINGS,
    FINETUNE_ALGORITHMS,
    FRAME_CACHES,
    MIXED_PRECISION,
    RELABELS,
    TRAIN_LOSSES,
)
from de_distill.sim.env import CONDITIONS, EnvConfig
from de_distill.sim.objects import OBJECT_SETS, check_object_set
from de_distill.sim.seeds import EVAL_SEED
from de_distill.sim.task import ALL_PAIRS, StackTask
from de_distill.sim.tasks import parse_task


def _checked_list(value: str, check: Callable[[str], str], what: str,
                  choices: Iterable[str]) -> tuple[str, ...]:
    """A comma-separated list of names, each passed through ``check``."""
    names = tuple(n.strip() for n in value.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError(f"empty {what} list; choose from {', '.join(choices)}")
    try:
        return tuple(check(n) for n in names)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


SETS_HELP = (f"comma-separated object sets from {', '.join(OBJECT_SETS)}, or POOL:AXES: the "
             "train or heldout objects deformed along those shape axes (train:3)")


def _sets(value: str) -> tuple[str, ...]:
    return _checked_list(value, check_object_set, "set", OBJECT_SETS)


def _pairs(value: str) -> tuple[str, ...]:
    if value.strip() == "all":
        return tuple(p.name for p in ALL_PAIRS)
    names = [p for p in value.split(",") if p.strip()]
    if not names:
        raise argparse.ArgumentTypeError("empty task list; write e.g. red-on-blue,lift-green")
    try:
        return tuple(parse_task(p).name for p in names)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _stacks(value: str) -> tuple[str, ...]:
    return _checked_list(value, lambda p: StackTask.parse(p).name, "stack",
                         (p.name for p in ALL_PAIRS))


def _programs(value: str) -> tuple[str, ...]:
    return _checked_list(value, check_program, "program", PROGRAMS)


def _names(value: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in value.split(",") if n.strip())
    if not names:
        raise argparse.ArgumentTypeError("empty list; write e.g. observation.physics")
    return names


def _steps(value: str) -> tuple[int, ...]:
    try:
        steps = tuple(int(n) for n in value.split(",") if n.strip())
    except ValueError:
        steps = ()
    if not steps or min(steps) < 0:
        raise argparse.ArgumentTypeError(f"{value!r} is not a list of steps; write e.g. 0,10,20")
    return steps


def _number_from_0_to_1(what: str, one_allowed: bool) -> Callable[[str], float]:
    """An argparse type for a number in [0, 1], or in [0, 1) without ``one_allowed``."""

    def parse(value: str) -> float:
        try:
            number = float(value)
        except ValueError:
            number = -1.0
        if not (0.0 <= number <= 1.0 if one_allowed else 0.0 <= number < 1.0):
            raise argparse.ArgumentTypeError(f"{value!r} is not {what}")
        return number

    return parse


_fraction = _number_from_0_to_1("a fraction in [0, 1]", one_allowed=True)
_decay = _number_from_0_to_1("a decay in [0, 1); write e.g. 0.999 (0: none)", one_allowed=False)


def _task(value: str) -> str:
    try:
        return parse_task(value).text
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _any_task(value: str) -> str:
    from de_distill.dispatcher import parse_task

    try:
        return parse_task(value).text
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _positive_float(value: str) -> float:
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not 0 < number < float("inf"):  # also refuses nan and a word
        raise argparse.ArgumentTypeError(f"{value!r} is not a positive number")
    return number


def _int_at_least(minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer of at least ``minimum``."""
    def parse(value: str) -> int:
        try:
            n = int(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{value!r} is not an integer") from None
        if n < minimum:
            raise argparse.ArgumentTypeError(f"{value!r} must be at least {minimum}")
        return n
    return parse


_positive = _int_at_least(1)
_non_negative = _int_at_least(0)


def _ray_address(value: str) -> str:
    value = value.strip()
    if value in ("local", "auto") or re.fullmatch(r"(ray://)?[\w.-]+:\d{1,5}", value):
        return value
    raise argparse.ArgumentTypeError(f"{value!r} is not a Ray address; give local, auto, "
                                     "HOST:PORT or ray://HOST:PORT")


def _add_ray_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ray", type=_ray_address, default=None, metavar="ADDRESS",
                   help="run the workers as Ray actors on this cluster ('local' starts one)")


def _add_max_steps_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--max-steps", type=_positive, default=None,
                   help=f"time limit of an evaluation episode (default: {EnvConfig.max_steps}; "
                        f"programs: {PROGRAM_STEPS} a call)")


def _add_sweep_flags(p: argparse.ArgumentParser, sets: str, pairs: str, episodes: int) -> None:
    p.add_argument("--sets", type=_sets, default=_sets(sets),
                   help=SETS_HELP)
    p.add_argument("--pairs", type=_pairs, default=_pairs(pairs),
                   help=f"comma-separated tasks: TOP-on-BOTTOM pairs and lift-OBJECT lifts, or "
                        f"'all' for the six pairs (default: {pairs})")
    p.add_argument("--episodes", type=_positive, default=episodes, help="episodes per cell")
    _add_max_steps_flag(p)
    p.add_argument("--workers", type=_positive, default=1, help="parallel processes")
    _add_ray_flag(p)
    p.add_argument("--seed", type=int, default=EVAL_SEED,
                   help=f"first episode seed (default {EVAL_SEED}: unseen by collect and train)")
    p.add_argument("--out", type=Path, default=None, help="directory for results and videos")


DESCRIPTION = """\
Hindsight transfer for robot learning: turn a policy that knows one task ("stack red on
blue") into a Dispatcher/Executor controller that stacks any object on any other.

usual order: collect -> render -> train -> eval  (or `de-distill demo` for all four)"""

EXAMPLES = {
    "demo": "de-distill demo --out outputs/demo",
    "eval": "de-distill eval --policy checkpoint:runs/de/best --sets cubes,set1 --pairs all "
            "--out outputs/eval",
    "collect": "de-distill collect --teacher pretrained --sets cubes,set1 --episodes 50 "
               "--out data/teacher",
    "handovers": "de-distill handovers --policy checkpoint:runs/de/best --program triple-stack "
                 "--out data/handovers.npz",
    "render": "de-distill render --input data/teacher --out data/views --backend color",
    "merge": "de-distill merge data/views data/tower_views --out data/views_and_towers",
    "publish": "de-distill publish data/views --repo-id USER/rgb-stacking-views --dry-run",
    "export": "de-distill export data/teacher --format hdf5 --out teacher.hdf5",
    "import": "de-distill import teacher.hdf5 --out data/teacher_again",
    "train": "de-distill train --dataset data/views --arch executor --steps 3000 --out runs/de",
    "finetune": "de-distill finetune --policy runs/de/best --out runs/de_rl",
    "migrate": "de-distill migrate runs/de/best runs/de/last",
}
"""One example line per command, shown at the end of its --help."""

CACHE_HELP = ("where decoded frames live while training: memory, disk (RUN/frame_cache, read "
              "batch by batch, for datasets larger than RAM) or auto (memory while they take "
              "at most half the available RAM)")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors: the command, the flag and its problem, where help is."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

    def _get_values(self, action: argparse.Action, arg_strings: list[str]):
        # Python 3.12.1's argparse drops a '--' value before converting it, so `--steps=--`
        # set steps to [] unchecked: refuse it like any other bad value.
        if action.option_strings and action.nargs is None and arg_strings == ["--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: '--' is not a value")
        return super()._get_values(action, arg_strings)


class _HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Each option's default after its help, lists as written on the command line."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        shown_at_all = default is not None and default is not False and default != "" \
            and default is not argparse.SUPPRESS
        if action.option_strings and shown_at_all and "default" not in text:
            shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
            text += f" (default: {str(shown).replace('%', '%%')})"
        return text


def build_parser() -> argparse.ArgumentParser:
    """Every command and flag, in the order ``--help`` lists them (one flat list on purpose:
    each flag is one line to find)."""
    from de_distill import __version__

    parser = _Parser(prog="de-distill", description=DESCRIPTION, formatter_class=_HelpFormatter)
    parser.add_argument("--version", action="version", version=f"de-distill {__version__}")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add_command(name: str, help: str) -> argparse.ArgumentParser:
        """A command's parser: its defaults shown and its example at the end of --help."""
        return commands.add_parser(name, help=help, description=help,
                                   formatter_class=_HelpFormatter,
                                   epilog=f"example:\n  {EXAMPLES[name]}")
    demo = add_command("demo", help="the whole hindsight transfer on a small default")
    demo.add_argument("--out", type=Path, default=Path("outputs/demo"), help="report directory")
    demo.add_argument("--teacher", default="pretrained", help="teacher spec")
    demo.add_argument("--episodes", type=_positive, default=200, help="teacher episodes")
    demo.add_argument("--steps", type=_positive, default=4000, help="executor BC steps")
    demo.add_argument("--eval-episodes", type=_positive, default=10, help="episodes per cell")
    _add_max_steps_flag(demo)

    ev = add_command("eval", help="success of policies over object sets and colour pairs")
    ev.add_argument("--policy", action="append", default=None,
                    help="teacher spec (repeatable): scripted, pretrained, checkpoint:PATH, "
                         "ensemble:PATH+PATH (their mean action), lerobot:PATH, "
                         "plugin:MODULE:FACTORY")
    _add_sweep_flags(ev, "cubes", "all", 10)
    ev.add_argument("--condition", choices=CONDITIONS, default="none",
                    help="scene variation of the robustness study")
    ev.add_argument("--program", choices=tuple(PROGRAMS), default="",
                    help="evaluate a dispatcher program instead of single pairs")
    ev.add_argument("--switch", choices=SWITCH_RULES, default="time",
                    help="when a program moves to its next call: after its time limit, or "
                         "on the sub-task's success signal")
    ev.add_argument("--retries", type=_non_negative, default=0,
                    help="turns a program's dispatcher may add to repeat a call whose stack "
                         "does not stand when its turn ends (default 0: the paper's programs)")
    ev.add_argument("--videos", type=int, default=1, help="rollout videos per policy")

    co = add_command("collect", help="record a teacher's episodes as a LeRobot dataset")
    co.add_argument("--teacher", default="scripted",
                    help="scripted | pretrained | lerobot:PATH | plugin:MODULE:FACTORY")
    co.add_argument("--sets", type=_sets, default=_sets("cubes"),
                    help=SETS_HELP)
    co.add_argument("--task", type=_task, default="stack red on blue",
                    help="task for the teacher: a stack (red-on-blue) or a lift (lift-red)")
    co.add_argument("--stacked", type=_stacks, default=(),
                    help="stacks built into every episode's start, TOP-on-BOTTOM in order (a "
                         "program's switch point: --stacked red-on-blue --task green-on-red)")
    co.add_argument("--released", action="store_true",
                    help="with --stacked: the hand starts open over the last stack's top object, "
                         "the fingers beside its top or just above, as a call that switched "
                         "on success leaves it")
    co.add_argument("--toppled", action="store_true",
                    help="with --stacked: the last stack's top then lies tipped off beside its "
                         "bottom (--stacked red-on-blue --task red-on-blue --toppled: a retry "
                         "after a placement fell)")
    co.add_argument("--starts", type=Path, default=None,
                    help="a starts file (de-distill handovers): attempt A continues from its "
                         "recorded state A, with its seed, set, condition and task")
    co.add_argument("--condition", choices=CONDITIONS, default="none",
                    help="scene variation (four-objects: the magenta cube two towers use)")
    co.add_argument("--episodes", type=_positive, default=10, help="episodes to keep")
    co.add_argument("--out", type=Path, required=True, help="output dataset directory")
    co.add_argument("--images", action="store_true", help="lossless PNG images instead of video")
    co.add_argument("--vcodec", choices=VIDEO_CODECS, default="h264", help="video encoder")
    co.add_argument("--image-size", type=_positive, default=64, help="camera resolution")
    co.add_argument("--successful-only", action="store_true", help="keep successful episodes")
    co.add_argument("--action-noise", type=float, default=0.0, metavar="SIGMA",
                    help="add Gaussian noise of this std to the teacher's velocities before they "
                         "are stepped, recording its own actions (DART: states beside its path, "
                         "labelled with its corrections)")
    co.add_argument("--workers", type=_positive, default=1, help="rollout processes")
    _add_ray_flag(co)
    co.add_argument("--seed", type=int, default=0, help="seed of the first attempt")
    co.add_argument("--resume", action="store_true", help="continue an interrupted collection")
    co.add_argument("--max-attempts", type=_positive, default=None,
                    help="give up after this many attempts (default 10 x episodes)")
    co.add_argument("--repo-id", default="", help="LeRobot repo id stored in the dataset")

    ho = add_command("handovers", help="record where an executor's program calls hand over "
                                       "(starts for collect --starts)")
    ho.add_argument("--policy", required=True,
                    help="the executor: checkpoint:PATH, ensemble:PATH+PATH, lerobot:PATH, "
                         "scripted, ...")
    ho.add_argument("--program", choices=tuple(PROGRAMS), default="triple-stack",
                    help="program to run")
    ho.add_argument("--sets", type=_sets, default=_sets("cubes"), help=SETS_HELP)
    ho.add_argument("--episodes", type=_positive, default=100, help="program episodes to run")
    ho.add_argument("--seed", type=int, default=200_000,
                    help="seed of the first episode (keep it apart from evaluation seeds)")
    ho.add_argument("--switch", choices=SWITCH_RULES, default="success",
                    help="when the program moves to its next call")
    ho.add_argument("--at", type=_steps, default=(0, 10, 20),
                    help="steps into each recorded call at which to keep the state (0,10,20)")
    ho.add_argument("--calls", type=_steps, default=(),
                    help="calls (from 1) whose states to keep, e.g. 1,2 (1: the policy's own "
                         "approach to its first stack; default: every call after the first)")
    ho.add_argument("--workers", type=_positive, default=2, help="rollout processes")
    ho.add_argument("--out", type=Path, required=True, help="the starts file to write (.npz)")

    re_ = add_command("render", help="re-render a dataset through the dispatcher")
    re_.add_argument("--input", type=Path, required=True, help="source LeRobot dataset")
    re_.add_argument("--out", type=Path, required=True, help="output dataset directory")
    re_.add_argument("--representation", choices=tuple(REPRESENTATIONS), default="mask+edge",
                     help="what the executor sees per camera")
    re_.add_argument("--backend", choices=tuple(SEGMENTERS), default="sim",
                     help="segmentation: simulator ground truth, colour, or OWL-ViT")
    re_.add_argument("--edges", choices=(*EDGE_METHODS, AUTO_EDGES), default=None,
                     help="edge channel: canny of the whole image, silhouette: outlines of the "
                          "foreground only (no background texture; sim or color backend), or "
                          "auto (the default): silhouette where the backend allows it, else canny")
    re_.add_argument("--task", type=_any_task, default=None,
                     help="task override, e.g. 'stack green on red'")
    re_.add_argument("--owlvit-model", default="", help="OWL-ViT model directory")
    re_.add_argument("--image-size", type=_positive, default=0,
                     help="side of the views (default: the recorded images'); another size "
                          "renders them from the physics (sim backend, silhouette edges)")
    re_.add_argument("--extra-cameras", type=_names, default=(),
                     help="comma-separated cameras the source did not record to view as well, "
                          "e.g. wrist (the hand's camera), rendered from the physics (sim "
                          "backend, silhouette edges)")

    me = add_command("merge", help="several datasets as one (LeRobot's merge, our metadata "
                     "joined)")
    me.add_argument("inputs", type=Path, nargs="+", help="dataset directories, in order")
    me.add_argument("--out", type=Path, required=True, help="output dataset directory")
    me.add_argument("--drop", type=_names, default=(),
                    help="comma-separated features to leave out, e.g. observation.physics "
                         "(its size differs between scene conditions)")

    pu = add_command("publish", help="validate a dataset, write its card, push it to the hub")
    pu.add_argument("dataset", type=Path, help="dataset directory")
    pu.add_argument("--repo-id", required=True, help="hub repository, USER/NAME")
    pu.add_argument("--dry-run", action="store_true",
                    help="validate and print the card; write and upload nothing")
    pu.add_argument("--private", action="store_true", help="create a private repository")

    ex = add_command("export", help="write a dataset as a robomimic-style HDF5 file")
    ex.add_argument("dataset", type=Path, help="dataset directory")
    ex.add_argument("--format", choices=("hdf5",), default="hdf5", help="file format")
    ex.add_argument("--out", type=Path, required=True, help="output .hdf5 file")

    mi = add_command("migrate", help="add LeRobot processors to checkpoints saved without "
                     "them (then lerobot-eval --policy.path runs them)")
    mi.add_argument("checkpoints", type=Path, nargs="+", help="checkpoint directories")

    im = add_command("import", help="read a robomimic-style HDF5 file into a LeRobot dataset")
    im.add_argument("file", type=Path, help="HDF5 file")
    im.add_argument("--out", type=Path, required=True, help="output dataset directory")
    im.add_argument("--videos", action="store_true", help="store cameras as video")

    tr = add_command("train", help="behaviour-clone a student on a LeRobot dataset")
    tr.add_argument("--dataset", type=Path, nargs="+", required=True,
                    help="training dataset directory; several train as their merge would "
                         "(the same views), without writing it")
    tr.add_argument("--dataset-weights", type=_positive_float, nargs="+", default=(),
                    help="each --dataset's share of every batch, in order (default: each "
                         "frame equally likely)")
    tr.add_argument("--start-weight", type=_positive_float, default=1.0,
                    help="draw each episode's first --start-frames frames this many times as "
                         "often as its others (what follows a start or a switch point)")
    tr.add_argument("--start-frames", type=_positive, default=20,
                    help="how many first frames of each episode --start-weight weighs")
    tr.add_argument("--arch", choices=ARCHITECTURE_NAMES, default="executor",
                    help="D/E executor on dispatcher views, or monolithic on RGB")
    tr.add_argument("--out", type=Path, required=True, help="run directory")
    tr.add_argument("--steps", type=_positive, default=3000, help="optimiser steps")
    tr.add_argument("--batch-size", type=_positive, default=256, help="frames per step")
    tr.add_argument("--lr", type=float, default=1e-3, help="learning rate (cosine to 0.1x)")
    tr.add_argument("--eval-every", type=int, default=1000, help="steps between rollouts")
    tr.add_argument("--eval-episodes", type=_positive, default=10, help="episodes per set")
    tr.add_argument("--eval-sets", type=_sets, default=(), help="sets to evaluate on")
    tr.add_argument("--eval-max-steps", type=_positive, default=400,
                    help="episode length of the closed-loop checks")
    tr.add_argument("--no-final-eval", dest="final_eval", action="store_false",
                    help="no closed-loop check at the end (best/ keeps the last evaluated "
                         "weights, or the final ones if none was)")
    tr.add_argument("--dagger-rounds", type=int, default=0, help="DAgger rounds after BC")
    tr.add_argument("--dagger-episodes", type=_positive, default=10,
                    help="student episodes the teacher relabels per round")
    tr.add_argument("--dagger-steps", type=_positive, default=1000,
                    help="optimiser steps after each round")
    tr.add_argument("--dagger-max-steps", type=_positive, default=400,
                    help="episode length of the DAgger rollouts")
    tr.add_argument("--dagger-stacked", type=_stacks, default=(),
                    help="stacks built into every second DAgger episode's start, TOP-on-BOTTOM "
                         "(a program's switch point: --dagger-stacked blue-on-green)")
    tr.add_argument("--channels", type=_positive, nargs=3, default=None, metavar="C",
                    help="widths of the network's three ResNet blocks (default 8 16 32, or "
                         "the --init-from checkpoint's)")
    tr.add_argument("--embedding-dim", type=_positive, default=None,
                    help="size of each camera's embedding, the views' way into the MLP "
                         "(default 8, or the --init-from checkpoint's)")
    tr.add_argument("--yaw-bins", type=_positive, default=None, metavar="K",
                    help="also fit the wrist yaw rate as K classes over [-1, 1] (odd) and turn "
                         "at the best class's rate (default: regressed only, or the "
                         "--init-from checkpoint's)")
    tr.add_argument("--chunk-size", type=_positive, default=None, metavar="K",
                    help="predict each frame's next K actions and act with the temporal "
                         "ensemble of the chunks covering each step, as ACT (default 1: the "
                         "current action only, or the --init-from checkpoint's)")
    tr.add_argument("--keypoints", type=_non_negative, default=None, metavar="K",
                    help="also give the MLP each camera's K learnt keypoints (a spatial softmax "
                         "after the first block: where things are in the view; default 0, or "
                         "the --init-from checkpoint's)")
    tr.add_argument("--state-delta", type=_non_negative, default=None, metavar="K",
                    help="also give the executor how far its state moved over the last K steps "
                         "(the hand's own motion; default 0, or the --init-from checkpoint's)")
    tr.add_argument("--shift", type=_non_negative, default=None, metavar="PX",
                    help="random-shift augmentation: each sample's views move by up to PX "
                         "pixels (default 3; 0: none)")
    tr.add_argument("--loss", choices=TRAIN_LOSSES, default=None,
                    help="how the predicted velocities are scored: mse (default) or l1 (the "
                         "mean absolute error, ACT's: the median of what the data does, not "
                         "its mean)")
    tr.add_argument("--ema-decay", type=_decay, default=0.0, metavar="D",
                    help="evaluate and publish an exponential moving average of the weights "
                         "with this decay, e.g. 0.999 (default 0: the last step's weights)")
    tr.add_argument("--seed", type=int, default=0, help="seed of weights and batches")
    tr.add_argument("--mixed-precision", choices=MIXED_PRECISION, default="no",
                    help="bf16: bfloat16 autocast (~1.5x faster on CPUs with AMX, slower "
                         "without); auto: bf16 where the CPU has AMX-BF16")
    tr.add_argument("--init-from", default="",
                    help="start from this checkpoint's weights (RUN/best, or 'pretrained')")
    tr.add_argument("--resume", action="store_true", help="continue from RUN/last")
    tr.add_argument("--cache", choices=FRAME_CACHES, default="auto", help=CACHE_HELP)

    ft = add_command("finetune", help="improve an executor with RL on every colour pair "
                                         "(success-filtered self-imitation, or PPO + BC "
                                         "regulariser)")
    ft.add_argument("--policy", type=Path, required=True, help="executor checkpoint (RUN/best)")
    ft.add_argument("--out", type=Path, required=True, help="run directory")
    ft.add_argument("--algo", choices=FINETUNE_ALGORITHMS, default="self-imitation",
                    help="self-imitation: rounds of noisy rollouts, BC on the successes and "
                         "the BC data; ppo: PPO on a frozen encoder with a BC penalty")
    ft.add_argument("--pairs", type=_pairs, default=_pairs("all"),
                    help="comma-separated TOP-on-BOTTOM pairs, or 'all' for the six "
                         "(default: all)")
    ft.add_argument("--sets", type=_sets, default=("cubes",),
                    help=SETS_HELP)
    ft.add_argument("--num-envs", type=_positive, default=2, help="environment processes")
    ft.add_argument("--lr", type=float, default=None,
                    help="learning rate (default 1e-4 self-imitation, 3e-4 ppo)")
    ft.add_argument("--eval-episodes", type=_positive, default=2, help="per pair and set")
    ft.add_argument("--seed", type=int, default=0, help="seed of rollouts and updates")
    ft.add_argument("--resume", action="store_true", help="continue from RUN/last")
    si = ft.add_argument_group("self-imitation")
    si.add_argument("--rounds", type=_positive, default=3, help="rollout-then-train rounds")
    si.add_argument("--episodes", type=_positive, default=240, help="rollouts per round")
    si.add_argument("--round-steps", type=_positive, default=1000,
                    help="optimiser steps after each round")
    si.add_argument("--noise", type=float, default=0.1,
                    help="std of the velocity noise while rolling out")
    si.add_argument("--cell-weighting", choices=CELL_WEIGHTINGS,
                    default="uniform",
                    help="inverse-success: a success weighs 1/(its cell's success rate)")
    si.add_argument("--cell-sampling", choices=CELL_SAMPLINGS, default="uniform",
                    help="failure: later rounds visit each cell in proportion to its "
                         "failure rate so far")
    si.add_argument("--program", dest="programs", type=_programs, default=(),
                    help="comma-separated dispatcher programs that a share of the rollouts "
                         f"run, from {', '.join(PROGRAMS)}; their successful calls are "
                         "imitated and the in-run checks score them too")
    si.add_argument("--program-fraction", type=_fraction, default=0.5,
                    help="share of the rollouts that are programs (with --program)")
    si.add_argument("--switch-starts", type=_fraction, default=0.0,
                    help="share of the program rollouts that start at a later call, the "
                         "earlier calls' stacks built into the initial state")
    si.add_argument("--relabel", choices=RELABELS[1:], default="",
                    help="scripted: the privileged route (DAgger), every visited state kept "
                         "with the scripted expert's action; default: the executor's own "
                         "actions in the calls that succeeded")
    si.add_argument("--dataset", type=Path, nargs="+", default=None,
                    help="the BC datasets kept as anchor, several as their merge would be "
                         "(default: the ones the policy's run trained on)")
    si.add_argument("--cache", choices=FRAME_CACHES, default="auto", help=CACHE_HELP)
    ppo = ft.add_argument_group("ppo")
    ppo.add_argument("--steps", type=_positive, default=100_000, help="environment steps")
    ppo.add_argument("--bc-coef", type=float, default=1.0, help="weight of the BC regulariser")
    ppo.add_argument("--bc-grip-weight", type=float, default=0.1,
                     help="weight of the grip-logit error inside the BC regulariser")
    ppo.add_argument("--eval-every", type=_positive, default=20_000, help="env steps")
    return parser
