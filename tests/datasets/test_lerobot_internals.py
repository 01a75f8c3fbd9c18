"""LeRobot's dataset internals are used from one release only; another fails in one line.
(The contract itself - our episode writer against LeRobot's own - is
tests/datasets/test_episode_writer.py.)"""

import pytest

from de_distill.datasets.lerobot_internals import (
    SUPPORTED_LEROBOT,
    LeRobotVersionError,
    check_lerobot_version,
)


def test_the_installed_lerobot_is_the_supported_one():
    check_lerobot_version()


@pytest.mark.parametrize("found", ["0.6.0", "0.7.0", "none"])
def test_another_lerobot_is_refused_naming_both_versions(found):
    with pytest.raises(LeRobotVersionError) as exc:
        check_lerobot_version(found)
    message = str(exc.value)
    assert f"needs lerobot {SUPPORTED_LEROBOT} (found {found})" in message
    assert f"pip install 'lerobot[dataset,training]=={SUPPORTED_LEROBOT}'" in message
    assert "\n" not in message
