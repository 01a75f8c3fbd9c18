import json
import shutil

from de_distill.cli import main
from de_distill.datasets.features import METADATA_FILE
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


def test_merge_names_a_differing_feature_and_leaves_it_out_on_request(views, tmp_path, capsys):
    from lerobot.datasets.dataset_tools import modify_features

    bare = tmp_path / "bare"  # the same episodes without the physics state
    modify_features(open_dataset(views), remove_features="observation.physics",
                    output_dir=bare, repo_id="local/bare")
    shutil.copy(views / METADATA_FILE, bare / METADATA_FILE)
    capsys.readouterr()  # LeRobot's progress bars
    out = tmp_path / "both"
    assert main(["merge", str(views), str(bare), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert (f"cannot merge {bare}: its observation.physics is missing, float64 (65,) in {views}; "
            "leave it out with --drop observation.physics") in err
    assert not out.exists()
    assert main(["merge", str(views), str(bare), "--drop", "observation.nothing",
                 "--out", str(out)]) == 2
    assert "--drop observation.nothing: no input has it" in capsys.readouterr().err
    assert main(["merge", str(views), str(bare), "--drop", "observation.physics",
                 "--out", str(out)]) == 0
    single, merged = open_dataset(views), open_dataset(out)
    assert "observation.physics" not in merged.meta.features
    assert merged.meta.total_frames == 2 * single.meta.total_frames
    last = merged[len(merged) - 1]
    for key in ("observation.state", "action", "observation.images.front_left"):
        assert (last[key] == single[len(single) - 1][key]).all()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bare", "both"]


def test_merge_refuses_views_of_two_sizes_naming_the_fix(source, views, tmp_path, capsys):
    big = tmp_path / "big"
    assert main(["render", "--input", str(source), "--out", str(big), "--image-size", "128"]) == 0
    capsys.readouterr()
    assert main(["merge", str(views), str(big), "--out", str(tmp_path / "both")]) == 2
    err = capsys.readouterr().err
    assert "image (128, 128, 3), image (64, 64, 3)" in err
    assert "render them at one size (render --image-size)" in err and "--drop" not in err
    assert not (tmp_path / "both").exists()
