"""Teachers published by another installed package through the entry-point groups."""

import pytest

from de_distill.teachers import make_teacher


@pytest.fixture
def installed_plugin(tmp_path, monkeypatch):
    """A distribution on sys.path (as pip would install it) that publishes two entry points."""
    dist = tmp_path / "rgb_teachers-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: rgb-teachers\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text(
        "[de_distill.teachers]\n"
        "idle-arm = tests.teachers.plugin_teachers:make_idle\n"
        "[de_distill.teacher_loaders]\n"
        "idlefrom = tests.teachers.plugin_teachers:load_idle\n")
    monkeypatch.syspath_prepend(str(tmp_path))


def test_entry_point_teachers_and_loaders(installed_plugin):
    teacher = make_teacher("idle-arm")
    assert teacher.name == "idle"
    loaded = make_teacher("idlefrom:/some/where")
    assert loaded.name == "idle" and loaded.source == "/some/where"
    with pytest.raises(ValueError, match="idle-arm"):  # listed among the choices
        make_teacher("no-such-teacher")


def test_built_in_policy_teachers_need_no_entry_points(monkeypatch, tmp_path):
    """``pretrained`` and ``checkpoint:PATH`` are registered in code: a copy of the package
    that no installer has put on the entry-point index has them too."""
    from de_distill.distill import ExecutorConfig, ExecutorPolicy
    from de_distill.teachers import base

    monkeypatch.setattr(base, "entry_points", lambda group: [])
    assert make_teacher("pretrained").name == "de_monolithic"
    ExecutorPolicy(ExecutorConfig()).save_pretrained(tmp_path / "ckpt")
    assert make_teacher(f"checkpoint:{tmp_path / 'ckpt'}").name == "de_executor"
