"""What a new user reads first: the tool's help, its version, each command's defaults."""

import argparse

import pytest

from de_distill import __version__
from de_distill.cli import EXAMPLES, build_parser, main


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"de-distill {__version__}"


def test_help_says_what_the_tool_does_and_the_order_of_commands(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = capsys.readouterr().out
    first = text.split("\n\n")[1]
    assert first.startswith("Hindsight transfer for robot learning") and "``" not in text
    assert "collect -> render -> train -> eval" in text


def _subparser(command: str) -> argparse.ArgumentParser:
    subparsers = next(a for a in build_parser()._actions
                      if isinstance(a, argparse._SubParsersAction))
    return subparsers.choices[command]


@pytest.mark.parametrize("command", sorted(EXAMPLES))
def test_every_command_help_shows_defaults_and_an_example(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = " ".join(capsys.readouterr().out.split())  # argparse wraps lines
    assert text.endswith(f"example: {' '.join(EXAMPLES[command].split())}")
    assert EXAMPLES[command].startswith(f"de-distill {command}")
    for action in _subparser(command)._actions:
        default = action.default
        if action.option_strings and default not in (None, "", argparse.SUPPRESS) \
                and default is not False and "default" not in (action.help or ""):
            shown = ",".join(map(str, default)) if isinstance(default, tuple) else default
            assert f"(default: {shown})" in text, action.option_strings


def _fields(*classes) -> set[str]:
    import dataclasses

    return {f.name for cls in classes for f in dataclasses.fields(cls)}


def test_every_flag_reaches_its_commands_config():
    """The CLI fills configs from the flags named as their fields: a flag no field takes and
    no command reads by hand would be silently ignored."""
    from de_distill.datasets.collect import CollectConfig
    from de_distill.datasets.render import RenderConfig
    from de_distill.distill.bc import TrainConfig
    from de_distill.distill.ppo import FinetuneConfig
    from de_distill.distill.self_imitation import SelfImitationConfig
    from de_distill.eval.demo import DemoConfig
    from de_distill.eval.sweep import SweepConfig

    fields = {"demo": _fields(DemoConfig), "collect": _fields(CollectConfig) | {"images"},
              "render": _fields(RenderConfig), "train": _fields(TrainConfig),
              "finetune": _fields(FinetuneConfig, SelfImitationConfig) | {"algo", "round_steps"},
              "eval": _fields(SweepConfig) | {"policy", "videos"}}
    for command, taken in fields.items():
        flags = {a.dest for a in _subparser(command)._actions if a.dest != "help"}
        assert flags - taken == set(), command
