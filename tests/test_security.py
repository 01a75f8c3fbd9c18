"""Security: no file a user hands us is read by a loader that can unpickle, and plug-in code
runs only when named.

Pickle itself is used by design, but only between this program's own processes
(multiprocessing's pipes to its children, Ray's object store). Files are another matter: checkpoints
are safetensors + JSON, staged episodes and DAgger/self-imitation rounds are ``.npz`` read
with ``allow_pickle=False``, datasets are parquet/MP4/JSON, imports are HDF5 read as arrays.
The first test checks statically that no call in the package can unpickle a file; the
others hand each loader a pickle payload and check that it refuses it without running it.
(Hub tokens never reaching output or cards: tests/datasets/test_publish_hdf5.py.)
"""

import ast
import pickle
import sys
from pathlib import Path

import numpy as np
import pytest
from safetensors import SafetensorError

import de_distill
from de_distill.datasets.staging import Staging
from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.checkpoints import load_optimizer
from de_distill.distill.policy_teacher import load_policy
from de_distill.teachers import make_teacher

PACKAGE = Path(de_distill.__file__).parent
PICKLING_MODULES = {"pickle", "cPickle", "dill", "joblib", "cloudpickle", "shelve", "marshal"}


def _unpickling_calls(tree: ast.AST) -> list[tuple[int, str]]:
    """Calls that can unpickle a file: ``pickle.load``/``loads`` and kin, ``torch.load``
    without ``weights_only=True``, ``np.load(..., allow_pickle=True)``, ``eval``/``exec``."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
            if any(n.split(".")[0] in PICKLING_MODULES for n in names):
                found.append((node.lineno, "imports " + ", ".join(names)))
        if not isinstance(node, ast.Call):
            continue
        func, kwargs = node.func, {k.arg: k.value for k in node.keywords}
        name = ast.unparse(func)
        if name in ("eval", "exec"):
            found.append((node.lineno, name))
        elif name == "torch.load" and not (isinstance(kwargs.get("weights_only"), ast.Constant)
                                           and kwargs["weights_only"].value is True):
            found.append((node.lineno, "torch.load without weights_only=True"))
        elif name in ("np.load", "numpy.load") and isinstance(kwargs.get("allow_pickle"),
                                                              ast.Constant) \
                and kwargs["allow_pickle"].value is True:
            found.append((node.lineno, "np.load(allow_pickle=True)"))
    return found


def test_no_call_in_the_package_can_unpickle_a_file():
    hits = [f"{p.relative_to(PACKAGE)}:{line}: {what}" for p in sorted(PACKAGE.rglob("*.py"))
            for line, what in _unpickling_calls(ast.parse(p.read_text()))]
    assert not hits, "\n".join(hits)


def test_the_static_check_finds_each_kind_of_unpickling_call():
    source = ("import pickle\nimport torch, numpy as np\ntorch.load(f)\n"
              "torch.load(f, weights_only=True)\nnp.load(f, allow_pickle=True)\nnp.load(f)\n"
              "eval(s)\n")
    assert [line for line, _ in _unpickling_calls(ast.parse(source))] == [1, 3, 5, 7]


class _Payload:
    """Unpickling this creates a file: proof that a loader ran pickle."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "pwned"))


def test_a_pickle_posing_as_a_checkpoint_is_refused_unexecuted(tmp_path):
    ckpt = tmp_path / "ckpt"
    policy = ExecutorPolicy(ExecutorConfig())
    policy.save_pretrained(ckpt)
    assert {p.suffix for p in ckpt.iterdir()} == {".json", ".safetensors"}
    marker = tmp_path / "marker"
    (ckpt / "model.safetensors").write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(ValueError, match="is not a readable safetensors file"):
        load_policy(ckpt)
    (ckpt / "optimizer.safetensors").write_bytes(pickle.dumps(_Payload(marker)))
    (ckpt / "train_state.json").write_text("{}")
    with pytest.raises(SafetensorError, match="header"):
        load_optimizer(ckpt, None)
    assert not marker.exists()


def test_a_pickled_array_in_a_staged_episode_is_refused_unexecuted(tmp_path):
    staging = Staging(tmp_path / "staging")
    marker = tmp_path / "marker"
    np.savez(staging.root / "attempt_000000.npz",
             frames=np.array([_Payload(marker)], dtype=object))
    with pytest.raises(ValueError, match="allow_pickle=False"):
        staging.frames(0)
    assert not marker.exists()


def test_plugin_code_runs_only_when_named(tmp_path, monkeypatch):
    marker = tmp_path / "imported"
    (tmp_path / "sneaky_plugin.py").write_text(
        "from pathlib import Path\n"
        f"Path({str(marker)!r}).write_text('ran')\n"
        "from de_distill.teachers import make_teacher\n"
        "def make():\n    return make_teacher('scripted')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for spec in ("scripted", "pretrained"):
        make_teacher(spec)
    with pytest.raises(ValueError):
        make_teacher("sneaky_plugin")  # a bare name is a registry/entry-point lookup only
    assert not marker.exists() and "sneaky_plugin" not in sys.modules
    make_teacher("plugin:sneaky_plugin:make")
    assert marker.read_text() == "ran"
