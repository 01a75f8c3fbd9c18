import json

import av
import pytest

from de_distill.eval.demo import DemoConfig, run_demo


@pytest.mark.slow
def test_demo_pipeline_on_a_tiny_config(tmp_path):
    out = tmp_path / "demo"
    tiny = DemoConfig(out=str(out), teacher="scripted", episodes=2, steps=20, batch_size=16,
                      eval_episodes=1, max_steps=40, workers=1)
    table = run_demo(tiny)
    assert "| scripted | cubes |" in table and "checkpoint:" in table
    # The time limit reaches every closed-loop stage after collection.
    cells = json.loads((out / "results.json").read_text())
    assert len(cells) == 12 and all(c["max_steps"] == 40 >= c["mean_steps"] for c in cells)
    train_config = json.loads((out / "student" / "train_config.json").read_text())
    assert train_config["eval_max_steps"] == 40
    with av.open(str(out / "student_green-on-red.mp4")) as video:
        assert 0 < sum(1 for _ in video.decode(video=0)) <= 41
    report = (out / "report.md").read_text()
    assert "mean over the five unseen pairs" in report and "Timings" in report
    for name in ("results.json", "results.csv", "comparison.png", "student_green-on-red.mp4"):
        assert (out / name).stat().st_size > 0
    assert len(list(out.glob("heatmap_*.png"))) == 2
    # Finished stages are reused: a second run only re-evaluates cached cells.
    assert run_demo(tiny) == table


def test_demo_refuses_to_reuse_a_stage_made_with_other_settings(tmp_path):
    from de_distill.datasets.collect import CollectConfig, collect

    out = tmp_path / "demo"
    collect(CollectConfig(out=str(out / "teacher_episodes"), sets=("cubes",), episodes=1),
            progress=False)
    with pytest.raises(ValueError, match=r"other settings: sets \['cubes'\] \(now .*episodes 1 "
                                         r"\(now 2\); delete it or pass --out"):
        run_demo(DemoConfig(out=str(out), teacher="scripted", episodes=2, steps=20,
                            batch_size=16, eval_episodes=1, workers=1))
