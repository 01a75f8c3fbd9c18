"""Security: nothing is unpickled, plug-in code runs only when named.

(Hub tokens never reaching output or cards: tests/datasets/test_publish_hdf5.py.)
"""

import pickle
import re
import sys
from pathlib import Path

import pytest

import de_distill
from de_distill.distill import ExecutorConfig, ExecutorPolicy
from de_distill.distill.policy_teacher import load_policy
from de_distill.teachers import make_teacher

PACKAGE = Path(de_distill.__file__).parent
UNSAFE = re.compile(r"\bpickle\b|\bdill\b|\bjoblib\b|torch\.load\((?![^)]*weights_only=True)"
                    r"|allow_pickle\s*=\s*True|(?<![.\w])eval\(|(?<![.\w])exec\(")


def test_the_package_never_unpickles_or_evaluates_code():
    hits = [f"{p.relative_to(PACKAGE)}:{n}: {line.strip()}"
            for p in sorted(PACKAGE.rglob("*.py"))
            for n, line in enumerate(p.read_text().splitlines(), 1) if UNSAFE.search(line)]
    assert not hits, "\n".join(hits)


class _Payload:
    """Unpickling this creates a file: proof that a loader ran pickle."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "pwned"))


def test_a_pickle_posing_as_a_checkpoint_is_refused_unexecuted(tmp_path):
    ckpt = tmp_path / "ckpt"
    ExecutorPolicy(ExecutorConfig()).save_pretrained(ckpt)
    assert {p.suffix for p in ckpt.iterdir()} == {".json", ".safetensors"}
    marker = tmp_path / "marker"
    (ckpt / "model.safetensors").write_bytes(pickle.dumps(_Payload(marker)))
    with pytest.raises(Exception):  # noqa: B017 - any refusal will do, as long as it is one
        load_policy(ckpt)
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
