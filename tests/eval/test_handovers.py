import numpy as np

from de_distill.cli import main
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.starts import load_starts
from de_distill.sim.task import is_stacked


def test_handovers_save_starts_where_the_first_call_left_its_stack(tmp_path, capsys):
    """The scripted executor's triple stacks: one start per asked step of every episode whose
    first call finished with its stack standing (a rate with a margin), each a state in which
    that stack stands, tagged with its episode's seed and the second call's task."""
    out = tmp_path / "handovers.npz"
    argv = ["handovers", "--policy", "scripted", "--program", "triple-stack", "--episodes", "4",
            "--seed", "10", "--at", "0,10", "--workers", "1", "--out", str(out)]
    assert main(argv) == 0
    starts, condition = load_starts(out)
    assert condition == "none" and len(starts) >= 4
    assert [s.seed for s in starts] == sorted(s.seed for s in starts)
    assert {s.seed for s in starts} <= {10, 11, 12, 13}
    env = RGBStackingEnv(render_images=False)
    for start in starts:
        assert (start.object_set, start.task, start.keep) == ("cubes", "green-on-red",
                                                              ("red-on-blue",))
        obs, _ = env.reset(seed=start.seed, options={"start_state": start.physics})
        np.testing.assert_array_equal(obs["physics"], start.physics)
        assert is_stacked(env.scene, StackTask("red", "blue"), ignore_robot=True)
    assert main(argv) == 2
    assert "already exists; choose a new --out" in capsys.readouterr().err
    assert main([*argv[:-1], str(tmp_path / "late.npz"), "--at", "300"]) == 2
    assert "--at takes steps into a call from 0 to 299" in capsys.readouterr().err
    assert main([*argv[:-1], str(tmp_path / "late.npz"), "--calls", "3"]) == 2
    assert "--calls takes calls of triple-stack from 1 to 2, got [3]" in capsys.readouterr().err


def test_handovers_of_the_first_call_are_the_policys_own_approach(tmp_path):
    """``--calls 1``: states inside the first call, nothing stacked yet, the first call's task."""
    out = tmp_path / "first.npz"
    assert main(["handovers", "--policy", "scripted", "--episodes", "2", "--seed", "10",
                 "--at", "0,30", "--calls", "1", "--workers", "1", "--out", str(out)]) == 0
    starts, _ = load_starts(out)
    assert len(starts) == 4
    assert {(s.task, s.keep) for s in starts} == {("red-on-blue", ())}
    env = RGBStackingEnv(render_images=False)
    at_reset, _ = env.reset(seed=10)
    np.testing.assert_array_equal(starts[0].physics, at_reset["physics"])
    assert not np.array_equal(starts[1].physics, at_reset["physics"])
