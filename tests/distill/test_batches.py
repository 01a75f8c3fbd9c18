import torch
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from de_distill.datasets.features import ACTION, STATE
from de_distill.datasets.reading import open_dataset
from de_distill.distill import ExecutorConfig
from de_distill.distill.batches import frame_batch
from de_distill.distill.frame_cache import FrameCache
from de_distill.distill.training_data import episode_ends, episode_starts


def test_episode_ends_point_every_frame_at_its_episodes_last_frame():
    # two datasets one after another in the cache: episodes of 3 and 2 frames, then one of 2
    assert episode_ends([[3, 2], [2]]).tolist() == [2, 2, 2, 4, 4, 6, 6]


def test_chunk_targets_are_the_next_actions_lerobot_gives_with_the_configs_delta_indices(views):
    """Every frame's chunk of actions, as the trainer draws it from the frame cache, equals what
    LeRobot's own dataset returns for the config's ``action_delta_indices`` (lerobot-train's
    batches): the next actions within the episode, padded with its last one and flagged in
    ``action_is_pad`` past its end."""
    chunk = 6
    config = ExecutorConfig(chunk_size=chunk)
    dataset = open_dataset(views)
    lengths = list(dataset.meta.episodes["length"])
    cache = FrameCache.build(dataset, config.cameras)
    every = torch.arange(len(cache))
    batch = frame_batch(cache, every, config.cameras, episode_ends([lengths]), chunk)
    assert batch[ACTION].shape == (len(cache), chunk, 5)
    lerobot = LeRobotDataset(dataset.repo_id, root=views, video_backend="pyav",
                             delta_timestamps=resolve_delta_timestamps(config, dataset.meta))
    for i in every.tolist():
        item = lerobot[i]
        torch.testing.assert_close(batch[ACTION][i], item[ACTION])
        assert batch["action_is_pad"][i].tolist() == item["action_is_pad"].tolist()
    # the last frame of each episode has only itself ahead; the one before its end, two
    last = torch.cumsum(torch.tensor(lengths), 0) - 1
    assert batch["action_is_pad"][last].sum(1).tolist() == [chunk - 1] * len(lengths)
    assert batch["action_is_pad"][last - 1].sum(1).tolist() == [chunk - 2] * len(lengths)
    # one action a frame without chunking, as before
    assert frame_batch(cache, every, config.cameras)[ACTION].shape == (len(cache), 5)


def test_episode_starts_point_every_frame_at_its_episodes_first_frame():
    assert episode_starts([[3, 2], [2]]).tolist() == [0, 0, 0, 3, 3, 5, 5]


def test_earlier_states_are_the_ones_lerobot_gives_for_a_state_history(views):
    """With ``state_delta`` K each frame's state comes with the state K frames before, as
    LeRobot's dataset returns ``observation.state`` for delta timestamps (-K/fps, 0): the
    episode's first frame where the episode is younger than K frames."""
    k = 3
    config = ExecutorConfig(state_delta=k)
    dataset = open_dataset(views)
    lengths = list(dataset.meta.episodes["length"])
    cache = FrameCache.build(dataset, config.cameras)
    every = torch.arange(len(cache))
    batch = frame_batch(cache, every, config.cameras, episode_start=episode_starts([lengths]),
                        state_delta=k)
    assert batch[STATE].shape == (len(cache), 2, config.state_dim)
    lerobot = LeRobotDataset(dataset.repo_id, root=views, video_backend="pyav",
                             delta_timestamps={STATE: [-k / dataset.fps, 0.0]})
    for i in every.tolist():
        torch.testing.assert_close(batch[STATE][i], lerobot[i][STATE].float())
    first = torch.cumsum(torch.tensor(lengths), 0) - torch.tensor(lengths)
    torch.testing.assert_close(batch[STATE][first, 0], batch[STATE][first, 1])
    torch.testing.assert_close(batch[STATE][first + k, 0], batch[STATE][first, 1])
    assert frame_batch(cache, every, config.cameras)[STATE].shape == (len(cache),
                                                                      config.state_dim)
