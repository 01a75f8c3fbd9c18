"""The values the training commands accept, without importing torch (the CLI builds its
choice lists from these, and the modules that act on them check against the same tuples)."""

ARCHITECTURE_NAMES = ("executor", "monolithic")
"""``TrainConfig.arch``: the D/E executor on dispatcher views, or a monolithic student on
RGB (the classes behind each name: ``de_distill.distill.ARCHITECTURES``)."""
MIXED_PRECISION = ("no", "bf16", "auto")
"""``mixed_precision`` of BC and self-imitation (see ``distill.precision.autocast_bf16``)."""
FINETUNE_ALGORITHMS = ("self-imitation", "ppo")
"""``de-distill finetune --algo``."""
CELL_WEIGHTINGS = ("uniform", "inverse-success")
"""``SelfImitationConfig.cell_weighting``."""
CELL_SAMPLINGS = ("uniform", "failure")
"""``SelfImitationConfig.cell_sampling``."""
RELABELS = ("", "scripted")
"""``SelfImitationConfig.relabel``: the executor's own successful actions, or the scripted
expert's labels of every visited state (DAgger)."""
TRAIN_LOSSES = ("mse", "l1")
"""``ExecutorConfig.train_loss``: how BC scores the predicted velocities."""
FRAME_CACHES = ("memory", "disk", "auto")
"""Where BC and self-imitation keep decoded frames (see ``distill.frame_cache``)."""
