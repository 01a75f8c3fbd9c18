"""A dataset is checked before it is moved into place; a failed check publishes nothing."""


import pytest

import de_distill.datasets.episode_writer as episode_writer
from de_distill.cli import main
from de_distill.datasets.collect import staging_path
from de_distill.datasets.reading import open_dataset
from de_distill.datasets.recording import is_dataset, partial_path
from de_distill.datasets.verify import DatasetCheckError, verify_dataset


def _losing_the_last_episode_video(monkeypatch, silently: bool) -> None:
    """What happened when two runs shared an output: an episode video vanished before the
    join. Loud: the file is gone when the join starts; silent: a join that skips it."""
    if silently:
        join = episode_writer.concatenate_video_files
        monkeypatch.setattr(episode_writer, "concatenate_video_files",
                            lambda inputs, target, **kw: join(inputs[:-1], target, **kw))
        return
    join_videos = episode_writer.EpisodeArrayWriter._join_videos

    def unlinking_first(self, key):
        if len(self._videos[key].pending) > 1:
            self._videos[key].pending[-1].unlink()
        return join_videos(self, key)

    monkeypatch.setattr(episode_writer.EpisodeArrayWriter, "_join_videos", unlinking_first)


@pytest.mark.parametrize("silently,message", [
    (True, "the finished dataset failed its check (videos/"),
    (False, "is gone"),
])
def test_a_join_that_loses_an_episode_fails_leaves_out_alone_and_resume_recovers(
        tmp_path, monkeypatch, capsys, silently, message):
    out = tmp_path / "videos"
    args = ["collect", "--episodes", "3", "--out", str(out)]
    _losing_the_last_episode_video(monkeypatch, silently)
    assert main(args) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1] and "Traceback" not in "".join(err), err
    assert err[-1].startswith("de-distill collect: error:")
    assert not out.exists() and staging_path(out).is_dir()  # staged episodes kept
    monkeypatch.undo()
    assert main([*args, "--resume"]) == 0
    dataset = open_dataset(out)
    assert dataset.meta.total_episodes == 3 and not partial_path(out).exists()
    verify_dataset(out, [int(dataset.meta.episodes[i]["length"]) for i in range(3)])


def test_verify_counts_what_was_written(source):
    dataset = open_dataset(source)
    lengths = [int(dataset.meta.episodes[i]["length"]) for i in range(3)]
    verify_dataset(source, lengths)
    with pytest.raises(DatasetCheckError, match="holds 3 episodes.*4 episodes"):
        verify_dataset(source, [*lengths, 10])
    with pytest.raises(DatasetCheckError, match="were written"):
        verify_dataset(source, [lengths[0] + 1, *lengths[1:]])
    assert is_dataset(source)
