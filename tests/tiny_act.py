"""A tiny ACT policy trained with LeRobot's own API (a foreign policy for the tests)."""

from pathlib import Path


def train_tiny_act(data: Path, out: Path) -> Path:
    """Train a tiny ACT policy on dataset ``data`` for a few steps with LeRobot's own API and
    save it with its processors to ``out``."""
    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    meta = LeRobotDataset("local/data", root=data, video_backend="pyav").meta
    cfg = ACTConfig(chunk_size=4, n_action_steps=4, dim_model=32, n_heads=2, dim_feedforward=64,
                    n_encoder_layers=1, n_decoder_layers=1, use_vae=False,
                    pretrained_backbone_weights=None, device="cpu")
    policy = make_policy(cfg, ds_meta=meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=meta.stats)
    ds = LeRobotDataset("local/data", root=data, video_backend="pyav",
                        delta_timestamps={"action": [i / 20 for i in range(4)]})
    optimizer = torch.optim.Adam(policy.parameters(), 1e-3)
    for i, batch in enumerate(torch.utils.data.DataLoader(ds, batch_size=8, shuffle=True)):
        loss, _ = policy.forward(pre(batch))
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if i == 5:
            break
    for part in (policy, pre, post):
        part.save_pretrained(out)
    return out
