"""The dispatcher: task parsing, segmentation backends, mask/edge/pointer filters."""

from de_distill.dispatcher.dispatcher import (
    Dispatcher,
    check_fixed_cameras,
    reads_physics_only,
    scene_dispatcher,
)
from de_distill.dispatcher.parsing import ExecutorCall, TaskParseError, parse_task
from de_distill.dispatcher.representations import REPRESENTATIONS, pack_view
from de_distill.dispatcher.segmentation import (
    SEGMENTERS,
    ColorSegmenter,
    Segmenter,
    SimSegmenter,
    make_segmenter,
)

__all__ = [
    "REPRESENTATIONS", "SEGMENTERS", "ColorSegmenter", "Dispatcher", "ExecutorCall", "Segmenter",
    "SimSegmenter", "TaskParseError", "check_fixed_cameras", "make_segmenter", "pack_view",
    "parse_task", "reads_physics_only", "scene_dispatcher",
]
