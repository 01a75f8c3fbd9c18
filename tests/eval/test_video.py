import av

from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.policy_teacher import StudentTeacher
from de_distill.eval.video import rollout_video
from de_distill.sim import RGBStackingEnv, StackTask


def test_a_video_shows_views_larger_than_the_cameras_images(tmp_path):
    """A 128 px executor in a 64 px environment: the RGB row is scaled to the views' width."""
    policy = StudentTeacher(ExecutorPolicy(ExecutorConfig(image_size=128,
                                                          edge_method="silhouette")), "sim")
    env = RGBStackingEnv(object_set="cubes", max_steps=4)
    policy.bind(env)
    path, _ = rollout_video(tmp_path / "v.mp4", env, policy, StackTask("red", "blue"), seed=0,
                            scale=1)
    with av.open(str(path)) as video:
        frames = [f.to_ndarray(format="rgb24") for f in video.decode(video=0)]
    assert len(frames) == 4
    assert frames[0].shape == (2 * 128, 3 * 128, 3)
