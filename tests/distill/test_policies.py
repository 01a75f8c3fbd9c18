import numpy as np
import pytest
import torch

from de_distill.distill import ExecutorConfig, ExecutorPolicy, MonolithicConfig, MonolithicPolicy
from de_distill.distill.modeling_executor import two_hot
from de_distill.distill.policy_teacher import StudentTeacher, load_policy
from de_distill.distill.trunk import yaw_bin_centres
from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.env import STATE_NAMES
from de_distill.teachers import make_teacher
from de_distill.teachers.rollout import run_episode

STATE_DIM = ExecutorConfig().state_dim


def _batch(b=4, size=64):
    cams = ExecutorConfig().cameras
    batch = {f"observation.images.{c}": torch.rand(b, 3, size, size) for c in cams}
    return batch | {"observation.state": torch.randn(b, STATE_DIM),
                    "action": torch.rand(b, 5) * 2 - 1}


@pytest.mark.parametrize("policy_cls,config_cls", [(ExecutorPolicy, ExecutorConfig),
                                                   (MonolithicPolicy, MonolithicConfig)])
def test_forward_shapes_and_action_range(policy_cls, config_cls):
    policy = policy_cls(config_cls())
    loss, parts = policy.forward(_batch())
    assert loss.shape == () and set(parts) == {"mse", "grip_bce"}
    action = policy.select_action(_batch(6))
    assert action.shape == (6, 5)
    assert torch.all(action[:, :4].abs() <= 1) and set(action[:, 4].tolist()) <= {-1.0, 1.0}
    embeddings = policy.net.embed(torch.rand(2, 3, 3, 64, 64))
    assert embeddings.shape == (2, 3 * 8)  # an 8-D embedding per camera


def test_save_and_from_pretrained_round_trip(tmp_path):
    policy = ExecutorPolicy(ExecutorConfig(trained_task="stack red on blue"), dataset_stats={
        "observation.state": {"mean": np.arange(float(STATE_DIM)), "std": np.full(STATE_DIM, 2.0)}})
    policy.save_pretrained(tmp_path / "ckpt")
    assert {p.name for p in (tmp_path / "ckpt").iterdir()} == {"config.json", "model.safetensors"}
    again = load_policy(tmp_path / "ckpt")
    assert isinstance(again, ExecutorPolicy) and again.config.representation == "mask+edge"
    batch = _batch()
    torch.testing.assert_close(policy.select_action(batch), again.select_action(batch))
    torch.testing.assert_close(again.state_mean, torch.arange(float(STATE_DIM)))
    mono = MonolithicPolicy(MonolithicConfig())
    mono.save_pretrained(tmp_path / "mono")
    assert isinstance(load_policy(tmp_path / "mono"), MonolithicPolicy)
    with pytest.raises(ValueError, match="not a de-distill checkpoint"):
        load_policy(tmp_path)


def test_grip_sampling_draws_from_the_logit_and_replays_after_reset(tmp_path):
    torch.manual_seed(0)
    policy = ExecutorPolicy(ExecutorConfig(grip_sampling=True))
    with torch.no_grad():
        policy.net.mlp[-1].bias[4] = 0.0  # grip logit ~ 0: an even draw
        policy.net.mlp[-1].weight[4] = 0.0
    batch = {f"observation.images.{c}": torch.zeros(1, 3, 64, 64) for c in policy.config.cameras}
    batch["observation.state"] = torch.zeros(1, STATE_DIM)
    policy.reset()
    grips = [float(policy.select_action(batch)[0, 4]) for _ in range(40)]
    assert 10 < grips.count(1.0) < 30 and set(grips) == {1.0, -1.0}
    policy.reset()
    assert [float(policy.select_action(batch)[0, 4]) for _ in range(40)] == grips
    policy.save_pretrained(tmp_path / "ckpt")
    assert load_policy(tmp_path / "ckpt").config.grip_sampling
    policy.config.grip_sampling = False
    assert {float(policy.select_action(batch)[0, 4]) for _ in range(10)} == {-1.0}  # 0 > 0 fails


def test_checkpoint_teacher_acts_on_every_pair(tmp_path):
    ExecutorPolicy(ExecutorConfig()).save_pretrained(tmp_path / "ckpt")
    teacher = make_teacher(f"checkpoint:{tmp_path / 'ckpt'}")
    assert isinstance(teacher, StudentTeacher) and teacher.name == "de_executor"
    env = RGBStackingEnv(object_set="cubes", max_steps=20)
    teacher.bind(env)
    first = {}
    for pair in ("red-on-blue", "green-on-red"):
        task = StackTask.parse(pair)
        obs, _ = env.reset(seed=0, options={"task": task})
        teacher.reset(task)
        first[pair] = teacher.act(obs)
        # an untrained executor cannot stack in 20 steps: the episode runs to its limit
        assert run_episode(env, teacher, seed=0, task=task).steps == 20
    # the same scene through the dispatcher for another pair: other masks, another action
    assert not np.allclose(first["red-on-blue"], first["green-on-red"])
    obs, _ = env.reset(seed=0, options={"task": "green-on-red"})
    teacher.reset(StackTask("green", "red"))
    views = teacher.inputs(obs)
    labels = env.scene.segmentation()
    np.testing.assert_array_equal(views["front_left"][..., 0] > 0, labels["front_left"] == 2)


def test_the_shipped_pretrained_teacher_loads_and_acts():
    teacher = make_teacher("pretrained")
    assert teacher.name == "de_monolithic" and teacher.trained_task == StackTask("red", "blue")
    assert not teacher.uses_dispatcher
    # trained before the wrist load joined the state: it reads the first eight components
    assert teacher.policy.config.state_dim == 8 < len(STATE_NAMES)
    env = RGBStackingEnv(object_set="set1")
    teacher.bind(env)
    obs, _ = env.reset(seed=0)
    teacher.reset(StackTask("red", "blue"))
    action = teacher.act(obs)
    assert action.shape == (5,) and np.all(np.abs(action) <= 1)
    # It descends towards the objects from its start pose (a trained policy, not noise).
    for _ in range(40):
        obs, *_ = env.step(teacher.act(obs))
    assert env.scene.tcp_pos()[2] < 0.2


def test_the_edge_method_travels_from_the_dataset_to_the_acting_policy(source, tmp_path):
    """render --edges silhouette -> train records it -> the student's views in the simulator
    are silhouettes too, under any background (a canny student would see texture)."""
    from de_distill.datasets.render import RenderConfig, render_dataset
    from de_distill.dispatcher.filters import silhouette_filter
    from de_distill.distill.bc import TrainConfig, train

    views = render_dataset(RenderConfig(input=str(source), out=str(tmp_path / "views"),
                                        edges="silhouette"), progress=False)
    run = train(TrainConfig(dataset=str(views), out=str(tmp_path / "run"), steps=2,
                            batch_size=8, eval_every=0, final_eval=False, channels=(4, 8, 8)),
                progress=False)
    policy = load_policy(run / "best")
    assert policy.config.edge_method == "silhouette"
    for backend in ("sim", "color"):
        student = StudentTeacher(policy, backend)
        env = RGBStackingEnv(condition="background")
        student.bind(env)
        obs, _ = env.reset(seed=1, options={"task": "green-on-red"})
        student.reset(env.task)
        seen = student.inputs(obs)
        front = env.scene.foreground()
        for cam, view in seen.items():
            edges = silhouette_filter(front[cam]) > 0
            agree = ((view[..., 2] > 0) & edges).sum() / max(((view[..., 2] > 0) | edges).sum(), 1)
            assert agree == 1.0 if backend == "sim" else agree > 0.7, (backend, cam, agree)


def test_a_policy_of_fewer_state_components_reads_the_leading_ones():
    torch.manual_seed(0)
    policy = ExecutorPolicy(ExecutorConfig(state_dim=8, grip_sampling=False)).eval()
    policy.set_state_stats(torch.randn(8), torch.rand(8) + 0.5)
    batch = _batch(2)
    state = torch.randn(2, len(STATE_NAMES))
    act = lambda s: policy.select_action(batch | {"observation.state": s})  # noqa: E731
    torch.testing.assert_close(act(state), act(state[:, :8]))
    moved = state.clone()
    moved[:, 8:] += 5.0  # what it never saw does not move it
    torch.testing.assert_close(act(moved), act(state))
    moved[:, 2] += 1.0  # what it saw does
    assert not torch.allclose(act(moved), act(state))
    with pytest.raises(ValueError, match="reads a 8-component observation.state, got 7"):
        act(state[:, :7])


def test_missing_features_and_wrong_image_sizes_are_one_line_errors():
    policy = ExecutorPolicy(ExecutorConfig(cameras=("front_left",)))
    good = {"observation.images.front_left": torch.zeros(1, 3, 64, 64),
            "observation.state": torch.zeros(1, policy.config.state_dim)}
    assert policy.select_action(good).shape == (1, 5)
    with pytest.raises(ValueError, match="lacks observation.images.front_left"):
        policy.select_action({"observation.state": good["observation.state"]})
    with pytest.raises(ValueError, match="reads 64x64 images, got 96x96.*--env.image_size=64"):
        policy.select_action(good | {"observation.images.front_left": torch.zeros(1, 3, 96, 96)})


def test_an_executor_of_larger_views_sees_them_rendered_from_the_physics():
    """A 128 px executor in a 64 px environment (sim backend): the views a 128 px environment's
    dispatcher gives for the same state; other backends refuse in one line."""
    from de_distill.dispatcher import scene_dispatcher

    policy = ExecutorPolicy(ExecutorConfig(image_size=128, edge_method="silhouette"))
    cfg = policy.config
    student = StudentTeacher(policy, "sim")
    env, big = RGBStackingEnv(object_set="set1"), RGBStackingEnv(object_set="set1", image_size=128)
    student.bind(env)
    obs, _ = env.reset(seed=3, options={"task": "green-on-red"})
    big_obs, _ = big.reset(seed=3, options={"task": "green-on-red"})
    student.reset(env.task)
    dispatcher = scene_dispatcher(big.scene, "sim", cfg.representation, cfg.edge_method,
                                  tuple(cfg.cameras))
    dispatcher.set_task(env.task.text)
    expected = dispatcher.views({c: big_obs[c] for c in cfg.cameras}, big_obs["physics"])
    seen = student.inputs(obs)
    for cam in cfg.cameras:
        assert seen[cam].shape == (128, 128, 3) and seen[cam][..., 0].any()
        np.testing.assert_array_equal(seen[cam], expected[cam])
    assert student.act(obs).shape == (5,)
    colour = StudentTeacher(policy, "color")
    colour.bind(env)
    with pytest.raises(ValueError, match="reads 128x128 views.*image_size=128"):
        colour.reset(env.task)


@pytest.mark.parametrize(("representation", "edge_method", "renders"),
                         [("mask", "canny", True), ("mask+edge", "canny", False)])
def test_the_size_rule_is_the_dispatchers_physics_only_rule(representation, edge_method,
                                                            renders):
    """An executor without an edge channel reads its views from the physics alone whatever its
    edge method: another image size renders, as ``render --image-size`` makes it; with Canny
    edges (read from the camera image) it is refused in one line."""
    policy = ExecutorPolicy(ExecutorConfig(image_size=96, representation=representation,
                                           edge_method=edge_method))
    student, env = StudentTeacher(policy, "sim"), RGBStackingEnv(object_set="set1")
    student.bind(env)
    obs, _ = env.reset(seed=4, options={"task": "red-on-blue"})
    if not renders:
        with pytest.raises(ValueError, match="reads 96x96 views.*silhouette edges or none"):
            student.reset(env.task)
        return
    student.reset(env.task)
    seen = student.inputs(obs)
    for cam in policy.config.cameras:
        assert seen[cam].shape == (96, 96, 3) and seen[cam][..., 0].any()


def test_two_hot_labels_sum_to_one_and_average_to_the_value():
    values = torch.tensor([-1.0, -0.55, 0.0, 0.3, 1.0])
    labels = two_hot(values, 5)
    torch.testing.assert_close(labels.sum(1), torch.ones(5))
    torch.testing.assert_close(labels @ yaw_bin_centres(5), values)
    assert labels[0, 0] == 1 and labels[-1, -1] == 1 and (labels > 0).sum(1).max() <= 2


def test_yaw_bins_commit_to_a_turn_the_regression_averages_away():
    """Identical inputs, half labelled 'turn left at full rate' and half 'turn right': the
    regressed yaw rate settles near 0 (their mean); the classified one turns at full rate."""
    torch.manual_seed(0)
    batch = _batch(8, size=16)
    batch |= {key: value[:1].expand_as(value).clone() for key, value in batch.items()
              if key != "action"}
    batch["action"][:, 3] = torch.tensor([1.0, -1.0] * 4)
    turns = {}
    for bins in (0, 5):
        policy = ExecutorPolicy(ExecutorConfig(yaw_bins=bins, train_shift=0, image_size=16,
                                               channels=(4, 4, 4), hidden_dim=32))
        optimizer = torch.optim.Adam(policy.parameters(), lr=3e-3)
        for _ in range(100):
            loss, parts = policy.forward(batch)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        assert ("yaw_ce" in parts) == bool(bins)
        turns[bins] = abs(float(policy.eval().select_action(batch)[0, 3]))
    assert turns[0] < 0.2 and turns[5] == 1.0


def test_yaw_bins_travel_with_the_checkpoint_and_are_checked(tmp_path):
    policy = ExecutorPolicy(ExecutorConfig(yaw_bins=7))
    assert policy.net.mlp[-1].out_features == 5 + 7
    policy.save_pretrained(tmp_path / "ckpt")
    again = load_policy(tmp_path / "ckpt")
    assert again.config.yaw_bins == 7
    batch = _batch()
    torch.testing.assert_close(policy.select_action(batch), again.select_action(batch))
    assert set(again.select_action(batch)[:, 3].tolist()) <= set(yaw_bin_centres(7).tolist())
    with pytest.raises(ValueError, match="yaw_bins must be 0 or odd"):
        ExecutorConfig(yaw_bins=4)


def test_a_chunking_policy_acts_with_the_temporal_ensemble_of_its_chunks():
    """Constant input, so every step predicts the same chunk c (K=3): the action at step t
    averages c[t], c[t-1], ... c[0] from the chunks of steps 0..t (at most K), oldest weighted
    exp(0), the next exp(-m), ...; reset() starts over."""
    m = 0.5
    policy = ExecutorPolicy(ExecutorConfig(chunk_size=3, chunk_decay=m, grip_sampling=False))
    policy.eval()
    batch = _batch(2)
    velocity, grip_logit, _ = policy.net.chunk_heads(*policy._inputs(batch))
    close = torch.sigmoid(grip_logit)
    w = torch.exp(-m * torch.arange(3.0))

    def ensemble(t: int) -> tuple[torch.Tensor, torch.Tensor]:
        n = min(t + 1, 3)  # chunk j (oldest first) gives its step n - 1 - j
        weights = w[:n] / w[:n].sum()
        return (sum(weights[j] * velocity[:, n - 1 - j] for j in range(n)),
                sum(weights[j] * close[:, n - 1 - j] for j in range(n)))

    for t in range(5):
        got_velocity, got_close = policy.predict(batch)
        want_velocity, want_close = ensemble(t)
        torch.testing.assert_close(got_velocity, want_velocity)
        torch.testing.assert_close(got_close, want_close)
    assert not torch.allclose(ensemble(0)[0], ensemble(4)[0])
    policy.reset()
    torch.testing.assert_close(policy.predict(batch)[0], velocity[:, 0])
    action = policy.select_action(batch)
    assert action.shape == (2, 5) and set(action[:, 4].tolist()) <= {-1.0, 1.0}
    policy.config.chunk_decay = -100.0  # the newest chunk alone: this frame's first action
    for _ in range(4):
        torch.testing.assert_close(policy.predict(batch)[0], velocity[:, 0])
    chunk = policy.predict_action_chunk(batch)  # LeRobot's chunk API: this frame's, raw
    assert chunk.shape == (2, 3, 5)
    torch.testing.assert_close(chunk[..., :4], velocity)
    assert torch.equal(chunk[..., 4] > 0, grip_logit > 0)


def test_a_chunking_policy_fits_its_future_actions_but_not_the_padding():
    torch.manual_seed(0)
    policy = ExecutorPolicy(ExecutorConfig(chunk_size=4, train_shift=0))
    batch = _batch(3)
    batch["action"] = torch.rand(3, 4, 5) * 2 - 1
    batch["action_is_pad"] = torch.tensor([[False, False, True, True]] * 3)
    loss, parts = policy.forward(batch)
    garbage = dict(batch, action=batch["action"].clone())
    garbage["action"][:, 2:] = 5.0  # what the padding holds does not matter
    torch.testing.assert_close(policy.forward(garbage)[0], loss)
    garbage["action"][:, 1] = 5.0  # a real future action does
    assert policy.forward(garbage)[0].item() > loss.item() + 1
    with pytest.raises(ValueError, match="predicts 4 action"):
        policy.forward(_batch(3))  # one action a frame
    with pytest.raises(ValueError, match="chunk_size must be at least 1"):
        ExecutorConfig(chunk_size=0)
    with pytest.raises(ValueError, match="yaw_bins classify the current yaw rate only"):
        ExecutorConfig(chunk_size=4, yaw_bins=5)


def test_without_chunking_the_loss_is_the_per_frame_one_of_earlier_checkpoints():
    torch.manual_seed(0)
    policy = ExecutorPolicy(ExecutorConfig(train_shift=0))
    batch = _batch(5)
    velocity, grip_logit, _ = policy.net.heads(*policy._inputs(batch))
    action = batch["action"]
    want = torch.nn.functional.mse_loss(velocity, action[:, :4]) + \
        0.1 * torch.nn.functional.binary_cross_entropy_with_logits(grip_logit,
                                                                   (action[:, 4] > 0).float())
    torch.testing.assert_close(policy.forward(batch)[0], want)
    assert policy.net.mlp[-1].out_features == 5 and policy.config.action_delta_indices is None


def test_an_l1_policy_scores_its_velocities_by_their_absolute_error(tmp_path):
    torch.manual_seed(0)
    policy = ExecutorPolicy(ExecutorConfig(train_shift=0, train_loss="l1", chunk_size=2))
    batch = _batch(5)
    batch["action"] = torch.rand(5, 2, 5) * 2 - 1
    velocity, grip_logit, _ = policy.net.chunk_heads(*policy._inputs(batch))
    action = batch["action"]
    l1 = torch.nn.functional.l1_loss(velocity, action[..., :4])
    bce = torch.nn.functional.binary_cross_entropy_with_logits(grip_logit,
                                                               (action[..., 4] > 0).float())
    loss, parts = policy.forward(batch)
    torch.testing.assert_close(loss, l1 + 0.1 * bce)
    assert set(parts) == {"l1", "grip_bce"} and parts["l1"] == pytest.approx(l1.item())
    policy.config.train_loss = "mse"  # the same weights, scored by the squared error
    mse = torch.nn.functional.mse_loss(velocity, action[..., :4])
    torch.testing.assert_close(policy.forward(batch)[0], mse + 0.1 * bce)
    policy.config.train_loss = "l1"
    policy.save_pretrained(tmp_path / "ckpt")
    assert load_policy(tmp_path / "ckpt").config.train_loss == "l1"
    with pytest.raises(ValueError, match="train_loss must be one of mse, l1, got 'huber'"):
        ExecutorConfig(train_loss="huber")


def test_a_state_delta_policy_acts_on_the_states_it_remembers_as_it_was_trained(tmp_path):
    """``state_delta`` K: acting one state a step, the network gets what training gives it
    for the same episode, the state K steps back (the episode's first while younger) beside
    the current one; reset() forgets; the motion reaches the action; the statistics of the
    change travel with the checkpoint, and one state per frame in training is refused."""
    torch.manual_seed(0)
    k = 2
    policy = ExecutorPolicy(ExecutorConfig(state_delta=k, grip_sampling=False)).eval()
    assert policy.net.mlp[0].in_features == 8 * len(policy.config.cameras) + 2 * STATE_DIM
    policy.set_state_delta_std(torch.full((STATE_DIM,), 0.5))
    batch = _batch(2)
    states = torch.randn(6, 2, STATE_DIM)

    def net_input(earlier, now):
        return policy._inputs(batch | {"observation.state": torch.stack([earlier, now], 1)})[1]

    for _episode in range(2):
        for t in range(6):
            acting = policy._inputs(batch | {"observation.state": states[t]})[1]
            torch.testing.assert_close(acting, net_input(states[max(t - k, 0)], states[t]))
        policy.reset()
    delta = net_input(states[0], states[3])[:, STATE_DIM:]
    torch.testing.assert_close(delta, (states[3] - states[0]) / 0.5)
    # the same current state, different earlier ones: different actions
    images = policy._inputs(batch | {"observation.state": states[0]})[0]
    moving = policy.net(images, net_input(states[1], states[0]))[0]
    still = policy.net(images, net_input(states[0], states[0]))[0]
    assert not torch.allclose(moving, still)
    policy.save_pretrained(tmp_path / "delta")
    loaded = load_policy(tmp_path / "delta")
    assert loaded.config.state_delta == k
    torch.testing.assert_close(loaded.state_delta_std, torch.full((STATE_DIM,), 0.5))
    assert "state_delta_std" not in ExecutorPolicy(ExecutorConfig()).state_dict()
    policy.train()
    with pytest.raises(ValueError, match=r"trains on each frame's state and the one that many"):
        policy.forward(_batch(2))
    with pytest.raises(ValueError, match="state_delta must be 0"):
        ExecutorConfig(state_delta=-1)
