"""Feature names and specs of the LeRobot datasets this project writes."""

from __future__ import annotations

from de_distill.sim.env import STATE_NAMES

IMAGE_PREFIX = "observation.images."
STATE = "observation.state"
PHYSICS = "observation.physics"
ACTION = "action"
REWARD = "next.reward"
SUCCESS = "next.success"
DONE = "next.done"
ACTION_NAMES = ["vx", "vy", "vz", "wz", "grip"]
LEROBOT_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
"""Columns LeRobot adds to every dataset itself."""
METADATA_FILE = "meta/de_distill.json"
"""Our sidecar in a dataset's ``meta/``: per-episode set, seed, objects, teacher, success."""


def camera_key(camera: str) -> str:
    return IMAGE_PREFIX + camera


def camera_names(features: dict) -> list[str]:
    """Cameras of a LeRobot feature dict (keys ``observation.images.<camera>``)."""
    return [k[len(IMAGE_PREFIX):] for k, f in features.items()
            if k.startswith(IMAGE_PREFIX) and f.get("dtype") in ("image", "video")]


def recording_features(cameras: list[str], image_size: int, physics_size: int,
                       use_videos: bool) -> dict:
    """Features of a teacher recording: RGB cameras, proprio, physics, action, rewards."""
    image = {"dtype": "video" if use_videos else "image",
             "shape": (image_size, image_size, 3), "names": ["height", "width", "channels"]}
    features = {camera_key(c): dict(image) for c in cameras}
    features.update({
        STATE: {"dtype": "float32", "shape": (len(STATE_NAMES),), "names": list(STATE_NAMES)},
        PHYSICS: {"dtype": "float64", "shape": (physics_size,), "names": None},
        ACTION: {"dtype": "float32", "shape": (5,), "names": ACTION_NAMES},
        REWARD: {"dtype": "float32", "shape": (1,), "names": None},
        SUCCESS: {"dtype": "bool", "shape": (1,), "names": None},
        DONE: {"dtype": "bool", "shape": (1,), "names": None},
    })
    return features
