"""The RGB-stacking scene composed with dm_control's ``mjcf``: basket, cameras, gripper, props."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dm_control import mjcf

from de_distill.sim.backgrounds import PLAIN, Background, Texture
from de_distill.sim.objects import RGBA, ObjectSpec

BASKET_CENTRE = np.array([0.6, 0.0, 0.0498])
"""Centre of the basket floor's top surface (m, robot frame)."""
BASKET_HALF_SIZE = 0.25
"""Half the side of the square basket floor (m)."""
WALL_SLOPE_DEG = 25.5
"""Inclination of the four basket walls from the floor (degrees)."""

CAMERA_POSITIONS: dict[str, tuple[float, float, float]] = {
    "front_left": (0.970, -0.375, 0.235),
    "front_right": (0.970, 0.375, 0.235),
    "back_left": (0.060, -0.260, 0.390),
}
"""Benchmark camera positions in the robot frame; each looks at the basket centre."""
CAMERA_NAMES: tuple[str, ...] = tuple(CAMERA_POSITIONS)
CAMERA_FOVY = 30.0
WRIST_CAMERA = "wrist"
"""A camera on the hand beside the palm, looking down between the fingers: not one of the
benchmark's cameras, an extra view of the grasp. The sim backend turns it into executor views
from the physics; a moving camera has no fixed empty workspace for the colour backend."""
WRIST_CAMERA_POS = (0.0, 0.035, 0.09)
"""Its position in the hand frame (m): beside the palm, above the finger pads."""
WRIST_CAMERA_FOVY = 70.0
ALL_CAMERAS: tuple[str, ...] = (*CAMERA_NAMES, WRIST_CAMERA)
"""Every camera a scene has."""

FINGER_TRAVEL = 0.041
"""Stroke of each finger from fully open (0) to closed (m)."""
MAX_OPENING = 0.085
"""Distance between the finger pads when fully open (m), as the Robotiq 2F-85."""
FINGER_HALF_THICKNESS = 0.004
PAD_HALF_HEIGHT = 0.012
"""Half height of the finger pads, centred on the TCP (m)."""
PALM_HEIGHT = 0.062
"""Height of the palm's underside above the TCP (m): the deepest a grasp can reach."""


@dataclass(frozen=True)
class SceneLayout:
    """What a compiled scene contains besides the fixed basket and gripper."""

    objects: tuple[tuple[str, ObjectSpec], ...]
    """(name, spec) of each prop; a prop's name is its colour (``"red"``, ``"magenta"``)."""
    background: Background = PLAIN
    """Floor, walls, ground and light (the robustness study's backgrounds)."""


def _look_at_xyaxes(pos: np.ndarray, target: np.ndarray) -> list[float]:
    forward = target - pos
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return [*right.tolist(), *up.tolist()]


def _axis_quat(axis: list[float], angle: float) -> list[float]:
    return [np.cos(angle / 2), *(np.sin(angle / 2) * np.asarray(axis, dtype=float))]


def _quat_mul(a: list[float], b: list[float]) -> list[float]:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return [
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ]


FOREGROUND_GROUP = 1
"""MuJoCo geom group of the props and the gripper: hidden, it leaves the empty workspace."""


def _add_basket(root: mjcf.RootElement, background: Background) -> None:
    floor = background.floor
    if isinstance(floor, Texture):
        extra = ({"mark": "random", "markrgb": list(floor.rgb2), "random": floor.speckle}
                 if floor.builtin == "flat" else {"rgb2": list(floor.rgb2)})
        root.asset.add("texture", name="floor_tex", type="2d", builtin=floor.builtin,
                       rgb1=list(floor.rgb1), width=64, height=64, **extra)
        root.asset.add("material", name="floor_mat", texture="floor_tex",
                       texrepeat=[floor.repeat, floor.repeat])
    else:
        root.asset.add("material", name="floor_mat", rgba=[*floor, 1.0])
    root.asset.add("material", name="wall_mat", rgba=[*background.walls, 1.0])
    root.worldbody.add("geom", name="ground", type="plane", size=[1.5, 1.5, 0.1],
                       rgba=[*background.ground, 1.0])
    h = BASKET_HALF_SIZE
    root.worldbody.add(
        "geom", name="basket_floor", type="box", size=[h, h, BASKET_CENTRE[2] / 2],
        pos=[BASKET_CENTRE[0], BASKET_CENTRE[1], BASKET_CENTRE[2] / 2], material="floor_mat",
    )
    slope = np.deg2rad(WALL_SLOPE_DEG)
    half_len, half_thick = 0.06, 0.005
    for i in range(4):
        heading = i * np.pi / 2
        # Wall in its local frame: hinged at the floor edge (+x side), rising outwards.
        local = np.array([h + half_len * np.cos(slope), 0.0, half_len * np.sin(slope)])
        rot = np.array([[np.cos(heading), -np.sin(heading)], [np.sin(heading), np.cos(heading)]])
        xy = rot @ local[:2]
        root.worldbody.add(
            "geom", name=f"basket_wall{i}", type="box",
            size=[half_len, h + 2 * half_len, half_thick],
            pos=[BASKET_CENTRE[0] + xy[0], BASKET_CENTRE[1] + xy[1],
                 BASKET_CENTRE[2] + local[2]],
            quat=_quat_mul(_axis_quat([0, 0, 1], heading), _axis_quat([0, 1, 0], -slope)),
            material="wall_mat",
        )


def _add_gripper(root: mjcf.RootElement) -> None:
    start = [BASKET_CENTRE[0], 0.0, 0.3]
    root.worldbody.add("body", name="hand_mocap", mocap="true", pos=start)
    hand = root.worldbody.add("body", name="hand", pos=start, gravcomp=1)
    hand.add("freejoint", name="hand_free")
    hand.add("inertial", pos=[0, 0, 0.08], mass=0.6, diaginertia=[2e-3, 2e-3, 2e-3])
    grey = [0.2, 0.2, 0.22, 1.0]
    hand.add("geom", name="palm", type="box", size=[0.055, 0.02, 0.012],
             pos=[0, 0, PALM_HEIGHT + 0.012], rgba=grey, group=FOREGROUND_GROUP)
    hand.add("geom", name="wrist", type="cylinder", size=[0.025, 0.04], pos=[0, 0, 0.126],
             rgba=grey, group=FOREGROUND_GROUP)
    hand.add("site", name="tcp", pos=[0, 0, 0], size=[0.004], rgba=[1, 1, 0, 0])
    wrist = np.asarray(WRIST_CAMERA_POS)
    hand.add("camera", name=WRIST_CAMERA, pos=wrist.tolist(), fovy=WRIST_CAMERA_FOVY,
             xyaxes=_look_at_xyaxes(wrist, np.array([0.0, 0.012, -0.03])))
    finger_half_height = 0.037
    for side, sign in (("left", -1.0), ("right", 1.0)):
        x0 = sign * (MAX_OPENING / 2 + FINGER_HALF_THICKNESS)
        finger = hand.add("body", name=f"finger_{side}", pos=[x0, 0, 0], gravcomp=1)
        finger.add("joint", name=f"finger_{side}", type="slide", axis=[-sign, 0, 0],
                   range=[0, FINGER_TRAVEL], damping=20.0, armature=0.01)
        finger.add("geom", name=f"pad_{side}", type="box",
                   size=[FINGER_HALF_THICKNESS, 0.011, finger_half_height],
                   pos=[0, 0, finger_half_height - PAD_HALF_HEIGHT], mass=0.05,
                   friction=[1.5, 0.01, 0.001], condim=4, rgba=[0.1, 0.1, 0.1, 1.0],
                   group=FOREGROUND_GROUP)
        root.actuator.add("position", name=f"finger_{side}", joint=f"finger_{side}", kp=150,
                          ctrlrange=[0, FINGER_TRAVEL], forcerange=[-10, 10])
    root.equality.add("weld", name="hand_weld", body1="hand_mocap", body2="hand",
                      solref=[0.02, 1])


def prop_rgba(name: str) -> tuple[float, float, float, float]:
    """Display colour of a prop, named by its colour."""
    return RGBA[name]


def _add_prop(root: mjcf.RootElement, name: str, spec: ObjectSpec) -> None:
    root.asset.add("mesh", name=f"{name}_mesh", file=str(spec.mesh_path))
    body = root.worldbody.add("body", name=name, pos=[BASKET_CENTRE[0], 0.0, 0.5])
    body.add("freejoint", name=f"{name}_free")
    rgba = prop_rgba(name)
    body.add("geom", name=f"{name}_geom", type="mesh", mesh=f"{name}_mesh", mass=0.2,
             rgba=list(rgba), friction=[1.0, 0.005, 0.0001], condim=4, group=FOREGROUND_GROUP)


def build_scene(layout: SceneLayout) -> mjcf.RootElement:
    """Compose the MJCF model of one scene layout."""
    root = mjcf.RootElement(model="rgb_stacking")
    root.option.timestep = 0.005
    root.option.integrator = "implicitfast"
    root.option.cone = "elliptic"
    root.option.noslip_iterations = 2
    root.visual.quality.shadowsize = 0
    root.visual.quality.offsamples = 0
    look = layout.background
    root.visual.headlight.ambient = [look.ambient] * 3
    root.visual.headlight.diffuse = [look.light] * 3
    getattr(root.visual, "global").offwidth = 128 * len(ALL_CAMERAS)
    getattr(root.visual, "global").offheight = 256
    root.worldbody.add("light", name="top_light", pos=[0.6, 0, 1.5], dir=[0, 0, -1],
                       directional="true", castshadow="false", diffuse=[look.light] * 3)
    _add_basket(root, look)
    target = BASKET_CENTRE + np.array([0.0, 0.0, 0.02])
    for name, position in CAMERA_POSITIONS.items():
        pos = np.asarray(position)
        root.worldbody.add("camera", name=name, pos=pos.tolist(), fovy=CAMERA_FOVY,
                           xyaxes=_look_at_xyaxes(pos, target))
    _add_gripper(root)
    for name, spec in layout.objects:
        _add_prop(root, name, spec)
    return root
