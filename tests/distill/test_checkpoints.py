"""A checkpoint is published only once it loads back to the weights it was written from."""

import subprocess
import sys

import pytest
import torch

from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.checkpoints import save_checkpoint
from de_distill.distill.policy_teacher import load_policy


def test_a_checkpoint_that_does_not_load_back_keeps_the_previous_one(tmp_path, monkeypatch):
    torch.manual_seed(0)
    policy = ExecutorPolicy(ExecutorConfig())
    optimizer = torch.optim.Adam(policy.parameters())
    save_checkpoint(tmp_path / "last", policy, optimizer, {"step": 1})
    first = {k: v.clone() for k, v in policy.state_dict().items()}
    with torch.no_grad():
        for p in policy.parameters():
            p.add_(1.0)
    save = ExecutorPolicy.save_pretrained

    def truncating(self, directory, *args, **kwargs):  # a write cut short (disk, kill)
        save(self, directory, *args, **kwargs)
        weights = directory / "model.safetensors"
        weights.write_bytes(weights.read_bytes()[:100])

    monkeypatch.setattr(ExecutorPolicy, "save_pretrained", truncating)
    with pytest.raises(RuntimeError, match="does not load back.*previous checkpoint was kept"):
        save_checkpoint(tmp_path / "last", policy, optimizer, {"step": 2})
    kept = load_policy(tmp_path / "last").state_dict()
    assert all(torch.equal(kept[k], first[k]) for k in first)
    monkeypatch.undo()
    save_checkpoint(tmp_path / "last", policy, optimizer, {"step": 2})
    saved, mine = load_policy(tmp_path / "last").state_dict(), policy.state_dict()
    assert all(torch.equal(saved[k], mine[k]) for k in mine)


def test_a_fresh_process_reads_both_architectures_checkpoints(tmp_path):
    """The policy classes load lazily: reading a checkpoint's config in a process that has
    imported nothing else must still know our policy types (the demo's first step)."""
    from de_distill.distill import MonolithicConfig, MonolithicPolicy
    from de_distill.eval.sweep import weights_digest

    monolithic = tmp_path / "monolithic"
    MonolithicPolicy(MonolithicConfig(channels=(4, 8, 8))).save_pretrained(monolithic)
    load = ("from de_distill.distill.policy_teacher import load_policy; "
            "print(type(load_policy(sys.argv[1])).__name__)")
    digest = "from de_distill.eval.sweep import weights_digest; print(weights_digest(sys.argv[1]))"
    out = []
    for script, arg in ((load, str(monolithic)), (digest, f"checkpoint:{monolithic}")):
        done = subprocess.run([sys.executable, "-c", f"import sys; {script}", arg],
                              capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        out.append(done.stdout.splitlines()[-1])
    assert out == ["MonolithicPolicy", weights_digest(f"checkpoint:{monolithic}")]
