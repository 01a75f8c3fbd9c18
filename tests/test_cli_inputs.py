"""Bad-input suite: every validated CLI flag fuzzed with malformed values (hypothesis).

Each must end the command with exit code 2 and one line on stderr naming the flag (or the
bad value), and leave no output behind.
"""

import contextlib
import io
import re
import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from de_distill.cli import main
from de_distill.datasets.collect import CollectConfig, collect
from de_distill.datasets.render import RenderConfig, render_dataset
from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.sim.objects import OBJECT_SETS

TEXT = st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00"),
               max_size=24)
WORDS = st.from_regex(r"[A-Za-z][A-Za-z0-9_ -]{0,15}", fullmatch=True)


def _not_int(v: str) -> bool:
    return not re.fullmatch(r"\s*[+-]?\d+\s*", v)


def _not_float(v: str) -> bool:
    try:
        float(v)
    except ValueError:
        return True
    return False


NOT_INT = TEXT.filter(_not_int)
NOT_POSITIVE = st.one_of(NOT_INT, st.integers(max_value=0).map(str))
NOT_NON_NEGATIVE = st.one_of(NOT_INT, st.integers(max_value=-1).map(str))
NOT_FLOAT = TEXT.filter(_not_float)
NOT_SETS = st.one_of(WORDS.filter(lambda v: v.strip() not in OBJECT_SETS),
                     st.just(""), st.just(",,"), st.just("cubes,set9"))
NOT_PAIRS = st.one_of(WORDS.filter(lambda v: v.strip() != "all"), st.just("red-on-red"),
                      st.just("red-on-purple"), st.just(","))
NOT_TASK = st.one_of(WORDS, st.just("stack red on red"), st.just("stack purple on blue"))
NOT_RAY = WORDS.filter(lambda v: v.strip() not in ("local", "auto"))
NOT_TEACHER = st.one_of(WORDS.filter(lambda v: v not in ("scripted", "pretrained")),
                        st.just("plugin:nope:make"), st.just("checkpoint:/nonexistent"),
                        st.just("lerobot:/nonexistent"), st.just("ensemble:/nonexistent+/x"),
                        st.just("ensemble:/x+"))

NOT_POSITIVE_FLOAT = st.one_of(NOT_FLOAT, st.floats(max_value=0).map(str), st.just("nan"),
                               st.just("inf"))
NOT_DECAY = st.one_of(NOT_FLOAT, st.floats(max_value=-1e-6).map(str),
                     st.floats(min_value=1).map(str), st.just("nan"))
NOT_CHECKPOINT = st.one_of(WORDS.filter(lambda v: v != "pretrained"), st.just("/nonexistent"))


def _choice(valid: tuple[str, ...]):
    return WORDS.filter(lambda v: v not in valid)


REQUIRED = {
    "collect": ["--out", "{out}"],
    "eval": ["--out", "{out}"],
    "render": ["--input", "{src}", "--out", "{out}"],
    "train": ["--dataset", "{src}", "--out", "{out}"],
    "finetune": ["--policy", "{src}", "--out", "{out}"],
    "demo": ["--out", "{out}"],
}

FLAGS = [
    ("collect", "--episodes", NOT_POSITIVE), ("collect", "--workers", NOT_POSITIVE),
    ("collect", "--image-size", NOT_POSITIVE), ("collect", "--max-attempts", NOT_POSITIVE),
    ("collect", "--seed", NOT_INT), ("collect", "--sets", NOT_SETS),
    ("collect", "--task", NOT_TASK), ("collect", "--vcodec", _choice(("h264", "libsvtav1"))),
    ("collect", "--ray", NOT_RAY), ("collect", "--teacher", NOT_TEACHER),
    ("eval", "--episodes", NOT_POSITIVE), ("eval", "--workers", NOT_POSITIVE),
    ("eval", "--seed", NOT_INT), ("eval", "--sets", NOT_SETS), ("eval", "--pairs", NOT_PAIRS),
    ("eval", "--condition", _choice(("none", "background", "background:train",
                                     "background:heldout", "recolor", "four-objects",
                                     "single-object"))),
    ("eval", "--program", _choice(("two-towers", "triple-stack"))), ("eval", "--ray", NOT_RAY),
    ("eval", "--videos", NOT_INT), ("eval", "--policy", NOT_TEACHER),
    ("render", "--representation", _choice(("mask+edge", "pointer+edge", "mask"))),
    ("render", "--backend", _choice(("sim", "color", "owlvit"))),
    ("render", "--task", NOT_TASK),
    ("train", "--arch", _choice(("executor", "monolithic"))),
    ("train", "--mixed-precision", _choice(("no", "bf16", "auto"))),
    ("train", "--steps", NOT_POSITIVE), ("train", "--batch-size", NOT_POSITIVE),
    ("train", "--lr", NOT_FLOAT), ("train", "--eval-every", NOT_INT),
    ("train", "--eval-episodes", NOT_POSITIVE), ("train", "--eval-sets", NOT_SETS),
    ("train", "--dagger-rounds", NOT_INT), ("train", "--dagger-steps", NOT_POSITIVE),
    ("train", "--dagger-max-steps", NOT_POSITIVE),
    ("train", "--seed", NOT_INT), ("train", "--init-from", NOT_CHECKPOINT),
    ("train", "--dataset-weights", NOT_POSITIVE_FLOAT),
    ("train", "--start-weight", NOT_POSITIVE_FLOAT), ("train", "--start-frames", NOT_POSITIVE),
    ("train", "--shift", NOT_NON_NEGATIVE), ("train", "--keypoints", NOT_NON_NEGATIVE),
    ("train", "--state-delta", NOT_NON_NEGATIVE), ("train", "--ema-decay", NOT_DECAY),
    ("finetune", "--pairs", NOT_PAIRS), ("finetune", "--sets", NOT_SETS),
    ("finetune", "--steps", NOT_POSITIVE), ("finetune", "--num-envs", NOT_POSITIVE),
    ("finetune", "--bc-coef", NOT_FLOAT), ("finetune", "--bc-grip-weight", NOT_FLOAT),
    ("finetune", "--lr", NOT_FLOAT),
    ("finetune", "--eval-every", NOT_POSITIVE), ("finetune", "--eval-episodes", NOT_POSITIVE),
    ("finetune", "--algo", _choice(("self-imitation", "ppo"))),
    ("finetune", "--rounds", NOT_POSITIVE), ("finetune", "--episodes", NOT_POSITIVE),
    ("finetune", "--round-steps", NOT_POSITIVE), ("finetune", "--noise", NOT_FLOAT),
    ("finetune", "--cell-weighting", _choice(("uniform", "inverse-success"))),
    ("finetune", "--cell-sampling", _choice(("uniform", "failure"))),
    ("demo", "--episodes", NOT_POSITIVE), ("demo", "--steps", NOT_POSITIVE),
    ("demo", "--eval-episodes", NOT_POSITIVE),
]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, Path]:
    """Valid inputs, so that only the fuzzed flag can be at fault."""
    root = tmp_path_factory.mktemp("inputs")
    source = collect(CollectConfig(out=str(root / "rgb"), episodes=1, use_videos=False),
                     progress=False)
    views = render_dataset(RenderConfig(input=str(source), out=str(root / "views")),
                           progress=False)
    ExecutorPolicy(ExecutorConfig()).save_pretrained(root / "policy")
    return {"render": source, "train": views, "finetune": root / "policy"}


def _run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(argv)
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue()


@pytest.mark.parametrize("command,flag,values", FLAGS, ids=[f"{c} {f}" for c, f, _ in FLAGS])
@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_malformed_flag_values_exit_2_in_one_line(inputs, command, flag, values, data):
    value = data.draw(values)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "out"
        src = inputs[command] if command in inputs else Path(tmp) / "unused"
        argv = [command, *(a.format(out=out, src=src) for a in REQUIRED[command]),
                f"{flag}={value}"]
        code, err = _run(argv)
        lines = err.strip().splitlines()
        assert code == 2, (argv, err)
        assert len(lines) == 1 and lines[0].startswith(f"de-distill {command}: error:"), err
        assert flag in lines[0] or flag in ("--teacher", "--policy"), err
        assert "Traceback" not in err
        assert not out.exists(), f"{argv} left {out} behind"


@pytest.mark.parametrize("argv", [["train", "--dataset", "d", "--out", "o", "--steps=--"],
                                  ["finetune", "--policy", "p", "--out", "o", "--round-steps=--"]])
def test_a_double_dash_value_is_refused_not_dropped(argv):
    code, err = _run(argv)  # Python 3.12.1's argparse would set the flag to [] unchecked
    assert code == 2 and err.count("\n") == 1 and f"{argv[-1][:-3]}: '--' is not a value" in err
