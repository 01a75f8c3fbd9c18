"""Gymnasium environment of the RGB-stacking benchmark in MuJoCo."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from de_distill.sim.arena import (
    ALL_CAMERAS,
    CAMERA_NAMES,
    FINGER_TRAVEL,
    MAX_OPENING,
    SceneLayout,
)
from de_distill.sim.backgrounds import PLAIN, Background, draw_background
from de_distill.sim.initial_state import (
    build_stack,
    release_above,
    sample_initial_state,
    topple,
)
from de_distill.sim.lift import LiftTask
from de_distill.sim.objects import (
    COLOURS,
    EXTRA_PROP,
    check_object_set,
    draw_objects,
    object_spec,
)
from de_distill.sim.scene import Scene
from de_distill.sim.task import StackTask, shaped_reward
from de_distill.sim.tasks import Task, goal_holds, parse_task, task_stages

CONDITIONS: tuple[str, ...] = ("none", "background", "background:train", "background:heldout",
                               "recolor", "four-objects", "single-object")
"""Scene variations of the robustness study (``none`` is the benchmark scene; ``background``
is ``background:heldout``: a look per episode from ``sim.backgrounds``' held-out family)."""



def check_condition(condition: str) -> str:
    """``condition`` if it is one of ``CONDITIONS``, else a ValueError naming them."""
    if condition not in CONDITIONS:
        raise ValueError(f"unknown condition {condition!r}; choose from {', '.join(CONDITIONS)}")
    return condition


WORKSPACE_CENTRE = np.array([0.6, 0.0, 0.1698])
WORKSPACE_SIZE = np.array([0.25, 0.25, 0.2])
"""The benchmark's TCP box (full extents, m)."""
WORKSPACE_LOW = WORKSPACE_CENTRE - WORKSPACE_SIZE / 2
WORKSPACE_HIGH = WORKSPACE_CENTRE + WORKSPACE_SIZE / 2
MAX_LINEAR_SPEED = 0.07
"""Cartesian TCP speed limit (m/s) that action 1.0 maps to."""
MAX_YAW_RATE = 1.0
"""Wrist yaw rate limit (rad/s) that action 1.0 maps to."""
YAW_LIMIT = np.pi / 2
TARGET_LEASH = 0.02
"""Max distance of the commanded hand position from the actual hand (m)."""
YAW_LEASH = 0.25
"""Max difference of commanded and actual wrist yaw (rad)."""
STATE_NAMES: tuple[str, ...] = (
    "tcp_x", "tcp_y", "tcp_z", "yaw_cos", "yaw_sin", "opening", "opening_velocity", "grasp",
    "load_x", "load_y", "load_z",
)
"""Components of the proprioceptive ``state`` observation; ``load_*`` is the contact force
on the hand (:meth:`Scene.hand_load`). Datasets and checkpoints made before the load existed
hold the first eight; a policy reads the leading components it was trained on."""


@dataclass
class EnvConfig:
    """Configuration of :class:`RGBStackingEnv`."""

    object_set: str = "cubes"
    """Object set: ``cubes``, ``set1``..``set5``, ``train`` or ``heldout``."""
    image_size: int = 64
    """Side of the square camera images (64 or 128)."""
    cameras: tuple[str, ...] = CAMERA_NAMES
    """Cameras rendered into the observation."""
    render_images: bool = True
    """Render RGB images into observations (off for fast privileged rollouts)."""
    condition: str = "none"
    """Scene variation, one of ``CONDITIONS``."""
    control_dt: float = 0.05
    """Control period (s): 20 Hz."""
    max_steps: int = 400
    """Episode length in control steps."""
    success_hold_steps: int = 10
    """Consecutive steps the stack must hold (gripper released) to count as success."""
    terminate_on_success: bool = True
    """End the episode once success is reached."""
    settle_time: float = 1.0
    """Max simulated time for objects to come to rest at reset (s)."""


class RGBStackingEnv(gym.Env):
    """Stack TOP on BOTTOM, or lift an object, with a Cartesian parallel-jaw gripper, 5-D
    action in [-1, 1].

    Reset options: ``task`` (``"stack red on blue"``, ``"green-on-red"``, a pair, ``"lift-red"``),
    ``object_set`` and ``condition`` (overrides for this and later episodes), ``stacked``
    (``[(top, bottom), ...]`` or ``["TOP-on-BOTTOM", ...]``: stacks built into this episode's
    initial state, in order) and
    ``released`` (with ``stacked``: the hand starts open over the last stack's top object,
    the fingers beside its top or just above, where a program call that switched on success
    leaves it), ``toppled`` (with ``stacked``: then the last stack's top is tipped off its
    bottom and lies beside it, where a dispatcher with retries repeats the call) or
    ``start_state`` (a physics state, ``observation["physics"]`` of an episode
    reset with the same seed, object set and condition: the episode continues from exactly
    there, e.g. where a student's program call handed over).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, config: EnvConfig | None = None, **overrides: Any) -> None:
        config = config or EnvConfig()
        for key, value in overrides.items():
            if not hasattr(config, key):
                raise TypeError(f"unknown environment option {key!r}")
            setattr(config, key, value)
        check_object_set(config.object_set)
        check_condition(config.condition)
        unknown = set(config.cameras) - set(ALL_CAMERAS)
        if unknown:
            raise ValueError(f"unknown cameras {sorted(unknown)}; choose from {ALL_CAMERAS}")
        self.config = config
        self.render_mode = "rgb_array"
        self.n_substeps = round(config.control_dt / 0.005)
        self.task: Task = StackTask()
        self.scene: Scene | None = None
        self._rest_height = 0.0
        self._steps = 0
        self._held = 0
        # Build a first scene now: it fixes the physics-state size and checks the meshes.
        state_size = self._ensure_scene(self._layout(np.random.default_rng(0))).state_size()
        size = config.image_size
        spaces: dict[str, gym.Space] = {
            "state": gym.spaces.Box(-np.inf, np.inf, (len(STATE_NAMES),), np.float32),
            "physics": gym.spaces.Box(-np.inf, np.inf, (state_size,), np.float64),
        }
        if config.render_images:
            for cam in config.cameras:
                spaces[cam] = gym.spaces.Box(0, 255, (size, size, 3), np.uint8)
        self.observation_space = gym.spaces.Dict(spaces)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (5,), np.float32)

    # --- scene construction ------------------------------------------------------------
    def _layout(self, rng: np.random.Generator) -> SceneLayout:
        specs = draw_objects(self.config.object_set, rng)
        names: tuple[str, ...] = COLOURS
        if self.config.condition == "single-object":
            names = self.task.objects
        objects = tuple((n, specs[n]) for n in names)
        if self.config.condition == "four-objects":
            objects += ((EXTRA_PROP, object_spec("s0")),)
        return SceneLayout(objects=objects, background=self._background(rng))

    def _background(self, rng: np.random.Generator) -> Background:
        """The episode's look: drawn from a child of the episode's seed, so that the same seed
        places the same objects the same way whatever the background."""
        condition = self.config.condition
        if not condition.startswith("background"):
            return PLAIN
        child = np.random.default_rng(rng.bit_generator.seed_seq.spawn(1)[0])
        return draw_background(condition.partition(":")[2] or "heldout", child)

    def _ensure_scene(self, layout: SceneLayout) -> Scene:
        if self.scene is None or self.scene.layout != layout:
            if self.scene is not None:
                self.scene.close()
            self.scene = Scene(layout, self.config.image_size)
        return self.scene

    # --- gym API -----------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        if "object_set" in options:
            self.config.object_set = check_object_set(options.pop("object_set"))
        if "condition" in options:
            self.config.condition = check_condition(options.pop("condition"))
        stacks = [StackTask.parse(pair) for pair in options.pop("stacked", ())]
        released = bool(options.pop("released", False))
        toppled = bool(options.pop("toppled", False))
        for name, given in (("released", released), ("toppled", toppled)):
            if given and not stacks:
                raise ValueError(f"reset option {name} acts on the last stacked object: give "
                                 "stacked too")
        start_state = options.pop("start_state", None)
        if start_state is not None and (stacks or released):
            raise ValueError("reset option start_state is a whole physics state: give it "
                             "without stacked, released or toppled")
        if "task" in options:
            task = parse_task(options.pop("task"))
            self._check_task_objects(task, self._scene_props(task))
            self.task = task
        if options:
            raise ValueError(f"unknown reset options {sorted(options)}; use task, object_set, "
                             "condition, stacked, released, toppled, start_state")
        scene = self._ensure_scene(self._layout(self.np_random))
        recolored = self.task.distractors if self.config.condition == "recolor" else ()
        sample_initial_state(scene, self.np_random, hand_high=float(WORKSPACE_HIGH[2]),
                             recolored=recolored, settle_time=self.config.settle_time)
        for stack in stacks:
            self._check_task_objects(stack, scene.object_names)
            build_stack(scene, stack.top, stack.bottom, self.config.settle_time)
        if released:
            release_above(scene, stacks[-1].top, self.np_random, self.config.settle_time)
        if toppled:
            topple(scene, stacks[-1].top, stacks[-1].bottom, self.np_random,
                   self.config.settle_time)
        if start_state is not None:
            scene.set_state(start_state)
        self._steps = 0
        self._held = 0
        self._rest_height = self._task_rest_height()
        return self._observation(), self._info(holds=False)

    def set_task(self, task: str | tuple[str, ...] | Task) -> Task:
        """Switch the task mid-episode (dispatcher programs); success counting restarts."""
        task = parse_task(task)
        if self.config.condition == "single-object":
            raise ValueError("the single-object scene holds only its episode's two objects; "
                             "switch tasks with reset(options={'task': ...})")
        self._check_task_objects(task, self.scene.object_names)
        self.task = task
        self._held = 0
        self._rest_height = self._task_rest_height()
        return task

    def _task_rest_height(self) -> float:
        """The lifted object's centre height as the task begins (0 for other tasks)."""
        if isinstance(self.task, LiftTask):
            return float(self.scene.object_pos(self.task.target)[2])
        return 0.0

    @property
    def rest_height(self) -> float:
        """The height a lift task measures from (see ``_task_rest_height``)."""
        return self._rest_height

    def _scene_props(self, task: Task) -> tuple[str, ...]:
        if self.config.condition == "single-object":
            return task.objects
        return COLOURS + ((EXTRA_PROP,) if self.config.condition == "four-objects" else ())

    def _check_task_objects(self, task: Task, present: tuple[str, ...]) -> None:
        missing = [o for o in task.objects if o not in present]
        if missing:
            raise ValueError(f"task {task.text!r} names {', '.join(missing)}, which is not in "
                             f"this scene ({', '.join(present)}); {EXTRA_PROP} exists only in "
                             "the four-objects condition")

    def step(self, action: np.ndarray):
        if self.scene is None:
            raise RuntimeError("call reset() before step()")
        action = np.asarray(action, dtype=np.float64)
        if action.shape != (5,):
            raise ValueError(
                f"action must have shape (5,) [vx, vy, vz, wz, grip], got {action.shape}"
            )
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action contains NaN or inf: {action.tolist()}")
        action = np.clip(action, -1.0, 1.0)
        scene, dt = self.scene, self.config.control_dt
        target, yaw = scene.mocap_pose()
        tcp, hand_yaw = scene.tcp_pos(), scene.tcp_yaw()
        target = target + action[:3] * MAX_LINEAR_SPEED * dt
        target = np.clip(target, tcp - TARGET_LEASH, tcp + TARGET_LEASH)
        target = np.clip(target, WORKSPACE_LOW, WORKSPACE_HIGH)
        yaw = float(np.clip(yaw + action[3] * MAX_YAW_RATE * dt, hand_yaw - YAW_LEASH,
                            hand_yaw + YAW_LEASH))
        yaw = float(np.clip(yaw, -YAW_LIMIT, YAW_LIMIT))
        scene.set_mocap_pose(target, yaw)
        scene.data.ctrl[:] = FINGER_TRAVEL if action[4] > 0.0 else 0.0
        mujoco.mj_step(scene.model, scene.data, nstep=self.n_substeps)
        # mj_step leaves positions and contacts one substep stale: bring them up to date so
        # that images, contacts and the recorded state all describe the same instant.
        mujoco.mj_forward(scene.model, scene.data)
        self._steps += 1
        holds = goal_holds(scene, self.task, self._rest_height)
        self._held = self._held + 1 if holds else 0
        info = self._info(holds)
        terminated = bool(info["success"] and self.config.terminate_on_success)
        truncated = self._steps >= self.config.max_steps and not terminated
        return self._observation(), info["reward"], terminated, truncated, info

    def render(self) -> np.ndarray:
        """The three cameras side by side (for videos)."""
        images = self.scene.render(CAMERA_NAMES)
        return np.concatenate([images[c] for c in CAMERA_NAMES], axis=1)

    def close(self) -> None:
        if self.scene is not None:
            self.scene.close()
            self.scene = None

    # --- observations ------------------------------------------------------------------
    def proprio(self) -> np.ndarray:
        scene = self.scene
        yaw = scene.tcp_yaw()
        return np.array([
            *scene.tcp_pos(), np.cos(yaw), np.sin(yaw), scene.opening() / MAX_OPENING,
            scene.opening_velocity(), float(scene.grasped_object() is not None),
            *scene.hand_load(),
        ], dtype=np.float32)

    def _observation(self) -> dict[str, np.ndarray]:
        obs = {"state": self.proprio(), "physics": self.scene.get_state()}
        if self.config.render_images:
            obs.update(self.scene.render(self.config.cameras))
        return obs

    def _info(self, holds: bool) -> dict[str, Any]:
        stages = task_stages(self.scene, self.task, self._rest_height)
        lift = isinstance(self.task, LiftTask)
        return {
            "task": self.task.text,
            "pair": self.task.name,
            "object_set": self.config.object_set,
            "objects": {n: s.object_id for n, s in self.scene.layout.objects},
            "stacked": holds and not lift,
            "lifted": holds and lift,
            "success": self._held >= self.config.success_hold_steps,
            "reward": shaped_reward(stages),
            "stages": stages,
            "step": self._steps,
        }
