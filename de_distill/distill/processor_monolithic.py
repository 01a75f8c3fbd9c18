"""LeRobot processors of the monolithic baseline: the executor's (same network, RGB in)."""

from __future__ import annotations

from de_distill.distill.processor_executor import make_de_executor_pre_post_processors

make_de_monolithic_pre_post_processors = make_de_executor_pre_post_processors
"""LeRobot looks the factory up by the policy type's name (``make_<type>_pre_post_processors``)."""
