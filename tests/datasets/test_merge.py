import json

from de_distill.cli import main
from de_distill.datasets.reading import open_dataset
from de_distill.datasets.recording import read_metadata
from de_distill.distill.views_settings import views_settings


def test_merge_joins_episodes_frames_and_metadata(views, tmp_path, capsys):
    out = tmp_path / "both"
    assert main(["merge", str(views), str(views), "--out", str(out)]) == 0
    single, merged = open_dataset(views), open_dataset(out)
    assert merged.meta.total_episodes == 2 * single.meta.total_episodes
    assert merged.meta.total_frames == 2 * single.meta.total_frames
    last = merged[len(merged) - 1]
    assert int(last["episode_index"]) == 2 * single.meta.total_episodes - 1
    for key in ("observation.state", "action"):  # the second copy's frames, unchanged
        assert (last[key] == single[len(single) - 1][key]).all()
    meta = read_metadata(out)
    assert len(meta["episodes"]) == 2 * single.meta.total_episodes
    assert meta["representation"] == read_metadata(views)["representation"]
    assert meta["merged_from"] == [str(views.resolve())] * 2
    # A student takes the same dispatcher settings from the merged dataset as from its parts.
    assert views_settings(out, "executor", "--dataset") == views_settings(views, "executor",
                                                                          "--dataset")
    assert f"dataset: {out}" in capsys.readouterr().out


def test_merge_refuses_different_views_and_an_existing_output(source, views, tmp_path, capsys):
    out = tmp_path / "mixed"
    assert main(["merge", str(views), str(source), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "cannot merge datasets of different representations" in err and "'rgb'" in err
    assert not out.exists() and not (tmp_path / "mixed.partial").exists()
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    assert main(["merge", str(views), str(views), "--out", str(out)]) == 2
    assert "exists; choose a new --out" in capsys.readouterr().err
    assert json.dumps(sorted(p.name for p in out.iterdir())) == '["keep.txt"]'
