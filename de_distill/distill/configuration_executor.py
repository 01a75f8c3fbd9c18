"""Configuration of the D/E executor student (a LeRobot ``PreTrainedConfig``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs.policies import PreTrainedConfig
from lerobot.configs.types import FeatureType, NormalizationMode, PolicyFeature
from lerobot.optim.optimizers import AdamWConfig
from lerobot.optim.schedulers import CosineDecayWithWarmupSchedulerConfig

from de_distill.distill.choices import TRAIN_LOSSES
from de_distill.sim.arena import CAMERA_NAMES
from de_distill.sim.env import STATE_NAMES


@PreTrainedConfig.register_subclass("de_executor")
@dataclass
class ExecutorConfig(PreTrainedConfig):
    """The D/E executor: per-camera dispatcher views + proprioception -> 5-D action."""

    cameras: tuple[str, ...] = CAMERA_NAMES
    """Camera features ``observation.images.<camera>`` the network reads, in order."""
    image_size: int = 64
    """Side of the square input images."""
    state_dim: int = len(STATE_NAMES)
    """Components of ``observation.state`` the network reads, the leading ones: training sets
    it from the dataset (8 for one recorded before the wrist load, whose checkpoints read the
    first eight of today's state)."""
    channels: tuple[int, ...] = (8, 16, 32)
    """Widths of the three ResNet blocks (per camera)."""
    embedding_dim: int = 8
    """Embedding size per camera."""
    keypoints: int = 0
    """Learnt keypoints per camera: the soft-argmax image coordinates of this many feature
    maps after the first ResNet block (a spatial softmax), given to the MLP beside each
    camera's embedding. 0: none. Checkpoints saved before this field existed load with 0."""
    hidden_dim: int = 256
    """Width of the three-layer MLP."""
    yaw_bins: int = 0
    """Wrist-yaw-rate classes over [-1, 1] (odd: one is 0); the policy turns at the
    best-scoring class's rate instead of the regressed one. 0: the yaw rate is regressed
    only. Checkpoints saved before this field existed load with this default."""
    chunk_size: int = 1
    """Actions the network predicts from each frame, the current one and the next
    ``chunk_size - 1`` (action chunking, as ACT): trained on each frame's next actions within
    its episode; it acts with the temporal ensemble of every chunk that covers the step.
    1: the current action only. Checkpoints saved before this field existed load with 1."""
    state_delta: int = 0
    """Also read how far ``observation.state`` moved over the last ``state_delta`` steps (the
    hand's and fingers' own motion, which one frame does not show), standardised by its
    spread in the training data; 0: the current state only. The policy keeps the earlier
    states itself when it acts; in training a batch's state is (B, 2, S): the state
    ``state_delta`` steps back (an episode's first frame where there is none), then the
    current one. Checkpoints saved before this field existed load with 0."""
    chunk_decay: float = 0.01
    """Temporal ensemble weights ``exp(-chunk_decay * i)``, ``i`` = 0 for the oldest chunk
    covering the step (ACT's m): 0 averages the chunks alike, positive favours the oldest,
    negative the newest (very negative: the current frame's first action alone)."""
    representation: str = "mask+edge"
    """Dispatcher representation the executor was trained on (``rgb``: no dispatcher)."""
    backend: str = "sim"
    """Dispatcher segmentation backend used when the policy acts in the simulator."""
    edge_method: str = "canny"
    """How the dispatcher made the edge channel the executor was trained on (``canny``,
    ``sobel`` or ``silhouette``; checkpoints from before the option are ``canny``)."""
    trained_task: str = "stack red on blue"
    """Task of the episodes it was trained on."""
    grip_sampling: bool = True
    """Act with a grip command drawn from Bernoulli(sigmoid(logit)) (from a generator
    re-seeded by ``reset()``: an episode still replays exactly); ``False``: ``logit > 0``.
    A logit hovering near 0 leaves a thresholded gripper undecided and the policy stuck; the
    headline BC student, 50 episodes on unseen pairs of sets 1-5: 28% thresholded, 48%
    sampled. Checkpoints saved before this field existed load with this default."""
    train_shift: int = 3
    """Random-shift augmentation in training: ``forward()`` in train mode moves each sample's
    views by up to this many pixels (zero fill), whichever trainer calls it
    (``TrainConfig.shift`` and ``SelfImitationConfig.shift`` set it)."""
    train_loss: str = "mse"
    """How ``forward()`` scores the predicted velocities against the data's: ``mse`` (the
    mean squared error) or ``l1`` (the mean absolute error, ACT's: it fits the median of
    what the data does in a state rather than the mean, so two ways the demonstrations go
    are not averaged into one). The grip's cross-entropy is added either way, weighted 0.1
    (``TrainConfig.loss`` sets it). Checkpoints saved before this field existed load with
    ``mse``."""
    optimizer_lr: float = 1e-3
    """AdamW learning rate (LeRobot optimizer preset)."""
    optimizer_weight_decay: float = 1e-4
    """AdamW weight decay."""
    normalization_mapping: dict[str, NormalizationMode] = field(default_factory=lambda: {
        "VISUAL": NormalizationMode.IDENTITY, "STATE": NormalizationMode.IDENTITY,
        "ACTION": NormalizationMode.IDENTITY})
    """What LeRobot's processors normalise: nothing (the state is standardised inside the
    policy, with statistics kept in its buffers; see ``processor_executor``)."""

    def __post_init__(self) -> None:
        super().__post_init__()
        self.cameras = tuple(self.cameras)
        self.channels = tuple(self.channels)
        if len(self.channels) != 3:
            raise ValueError("the executor's ResNet has three blocks: give three channels")
        if self.yaw_bins and (self.yaw_bins < 3 or self.yaw_bins % 2 == 0):
            raise ValueError(f"yaw_bins must be 0 or odd and at least 3 (one class is a yaw "
                             f"rate of 0), got {self.yaw_bins}")
        if self.chunk_size < 1:
            raise ValueError(f"chunk_size must be at least 1 (1: no chunking), got "
                             f"{self.chunk_size}")
        if self.chunk_size > 1 and self.yaw_bins:
            raise ValueError("yaw_bins classify the current yaw rate only: give chunk_size 1 "
                             "or yaw_bins 0")
        if self.state_delta < 0:
            raise ValueError(f"state_delta must be 0 (none) or a number of steps, got "
                             f"{self.state_delta}")
        if self.train_loss not in TRAIN_LOSSES:
            raise ValueError(f"train_loss must be one of {', '.join(TRAIN_LOSSES)}, got "
                             f"{self.train_loss!r}")
        if self.image_size % 16:
            raise ValueError(f"image_size must be a multiple of 16, got {self.image_size}")
        if not self.input_features:
            self.input_features = {
                f"observation.images.{c}": PolicyFeature(
                    FeatureType.VISUAL, (3, self.image_size, self.image_size))
                for c in self.cameras} | {
                "observation.state": PolicyFeature(FeatureType.STATE, (self.state_dim,))}
        if not self.output_features:
            self.output_features = {"action": PolicyFeature(FeatureType.ACTION, (5,))}

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> CosineDecayWithWarmupSchedulerConfig:
        """de-distill train's schedule: cosine from the learning rate to a tenth of it over the
        run (LeRobot fits the decay to ``--steps``)."""
        return CosineDecayWithWarmupSchedulerConfig(
            num_warmup_steps=0, num_decay_steps=10**9, peak_lr=self.optimizer_lr,
            decay_lr=0.1 * self.optimizer_lr)

    def validate_features(self) -> None:
        missing = [f"observation.images.{c}" for c in self.cameras
                   if f"observation.images.{c}" not in self.input_features]
        if missing:
            raise ValueError(f"input features lack {missing}")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int] | None:
        """With chunking, LeRobot's datasets hand each frame its next actions (and
        ``action_is_pad`` past the episode's end), as they do for ACT."""
        return list(range(self.chunk_size)) if self.chunk_size > 1 else None

    @property
    def reward_delta_indices(self) -> None:
        return None
