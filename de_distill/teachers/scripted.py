"""A privileged scripted expert for stacking and lifting: a function of the current physics
state only."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from de_distill.sim.arena import MAX_OPENING, PALM_HEIGHT
from de_distill.sim.env import (
    MAX_LINEAR_SPEED,
    MAX_YAW_RATE,
    WORKSPACE_HIGH,
    WORKSPACE_LOW,
    RGBStackingEnv,
)
from de_distill.sim.grasp_axes import GRASP_ANGLES, narrowest_axes
from de_distill.sim.lift import LiftTask
from de_distill.sim.scene import Scene
from de_distill.sim.task import StackTask, is_stacked
from de_distill.sim.tasks import Task
from de_distill.teachers.base import Teacher, register_teacher

OPEN, CLOSE = -1.0, 1.0


@dataclass(frozen=True)
class ExpertConfig:
    """Gains, gates and clearances of the scripted expert."""

    gain: float = 8.0
    """Proportional gain from position error (m) to velocity (m/s)."""
    yaw_gain: float = 5.0
    """Proportional gain from yaw error (rad) to yaw rate (rad/s)."""
    yaw_gate: float = 0.15
    """Max yaw error (rad) before descending onto the object."""
    xy_gate: float = 0.006
    """Max horizontal error (m) before descending onto the object or the target."""
    place_gate: float = 0.003
    """Max horizontal error (m) of the carried object over the bottom one before lowering."""
    z_gate: float = 0.006
    """Max height error (m) at the grasp pose before closing."""
    palm_clearance: float = 0.012
    """Least gap between the palm and the top of an object at the grasp pose (m): a tall
    object is grasped below its top, not pressed down by the palm."""
    approach_height: float = 0.05
    """Pre-grasp height above the grasp pose (m)."""
    max_grasp_width: float = 0.075
    """Widest object section the gripper tries to grasp (m)."""
    axis_tolerance: float = 0.004
    """Grasp axes within this width of the narrowest count as equally good (m)."""
    carry_clearance: float = 0.03
    """Height of the carried object's underside above the bottom object while moving (m)."""
    place_clearance: float = 0.003
    """Gap left under the carried object when lowering it onto the bottom object (m)."""
    slope_bias: float = 0.35
    """Where the bottom prop's top is a ridge (no face within 18 degrees of level), the
    fraction of the way from the ridge towards the gentler slope's centre to place TOP's
    centre of mass (set2's b3 on its side, without ``ridge_angle``: 64% -> 80% of those
    episodes, 0.2-0.4 alike; with it, 0.35: 36/36 on 100 seeds, 0.0: 32/36)."""
    ridge_angle: float = np.pi / 4
    """Where the bottom prop's top is a ridge, the carried object is turned (during transport)
    so that its sides cross the ridge at this angle, modulo 90 degrees: set to 45 degrees, a
    corner rather than a flat side meets the gentler slope, and the object settles instead of
    toppling off (set2's r5 on b3 on its side: 69/70 episodes vs 56/70 without turning)."""
    ridge_yaw_gate: float = 0.05
    """Max yaw error (rad) from that angle before lowering onto a ridge."""
    retreat_height: float = 0.12
    """Height of the TCP above the stacked object after release (m)."""
    lift_clearance: float = 0.08
    """How far above its resting height a lifted object's centre is raised and held (m)."""
    angles: np.ndarray = field(default_factory=GRASP_ANGLES.copy)
    """Candidate closing directions (rad), one period of the two-finger symmetry."""


@dataclass(frozen=True)
class GraspPlan:
    yaw: float
    """Wrist yaw whose closing direction crosses the object's narrowest section."""
    width: float
    """Object width along the closing direction (m)."""
    centre: np.ndarray
    """Horizontal centre of the object's extent in the grasp frame (m)."""


def plan_grasp(
    vertices: np.ndarray, com: np.ndarray, current_yaw: float, cfg: ExpertConfig
) -> GraspPlan:
    """Choose the grasp axis: among the near-narrowest ones, the one nearest the current yaw.

    The grasp centre is mid-way between the object's faces along the closing direction and
    level with its centre of mass ``com`` across it, so a long object hangs level.

    Picking the nearest of equally good axes (a cube has two, 90 degrees apart) keeps labels
    consistent for identical-looking states, which behaviour cloning needs.
    """
    widths, good = narrowest_axes(vertices, cfg.angles, cfg.axis_tolerance)
    candidates = np.flatnonzero(good)
    # A closing direction and its opposite are the same grasp: both yaws within the limits count.
    yaws = cfg.angles[candidates]
    yaws = np.where(np.abs(yaws + np.pi - current_yaw) < np.abs(yaws - current_yaw),
                    yaws + np.pi, yaws)
    yaws = np.where(yaws > np.pi / 2 + 1e-9, yaws - np.pi, yaws)
    best_k = int(np.argmin(np.abs(yaws - current_yaw)))
    k, yaw = candidates[best_k], float(yaws[best_k])
    u = np.array([np.cos(cfg.angles[k]), np.sin(cfg.angles[k])])
    v = np.array([-u[1], u[0]])
    along = vertices[:, :2] @ u
    centre = u * (along.max() + along.min()) / 2 + v * float(com[:2] @ v)
    return GraspPlan(yaw, float(widths[k]), centre)


def gentle_slope(triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Where a prop's top is a ridge (no face within 18 degrees of level), the triangles of
    its gentler slope and their normals (length: twice the area); None for a level top."""
    cross = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    level = cross[:, 2] / np.maximum(np.linalg.norm(cross, axis=1), 1e-12)  # cos(tilt)
    if level.max() >= 0.95:
        return None
    gentle = level >= level.max() - 0.02
    return triangles[gentle], cross[gentle]


def support_point(vertices: np.ndarray, triangles: np.ndarray, cfg: ExpertConfig) -> np.ndarray:
    """Horizontal point of a prop's top over which to put a carried object's centre of mass.

    The centre of the prop's upper part; on a ridge between two slopes (a tipped frustum),
    biased towards the gentler slope: a prop balanced on the ridge topples either way.
    """
    upper = vertices[vertices[:, 2] > vertices[:, 2].max() - 0.015, :2].mean(0)
    slope = gentle_slope(triangles)
    if slope is None:
        return upper
    faces, normals = slope
    area = np.linalg.norm(normals, axis=1)
    centre = (faces.mean(1)[:, :2] * area[:, None]).sum(0) / area.sum()
    return upper + cfg.slope_bias * (centre - upper)


def ridge_yaw(triangles: np.ndarray, yaw: float, cfg: ExpertConfig) -> float | None:
    """Wrist yaw nearest ``yaw`` that turns a carried object's sides ``cfg.ridge_angle`` off a
    prop's ridge (sides parallel to the gripper's fingers or across them); None without one."""
    slope = gentle_slope(triangles)
    if slope is None:
        return None
    normal = slope[1].sum(0)
    ridge = float(np.arctan2(normal[1], normal[0])) + np.pi / 2
    yaws = ridge + cfg.ridge_angle + np.pi / 2 * np.arange(-4, 5)
    yaws = yaws[np.abs(yaws) <= np.pi / 2]
    return float(yaws[np.argmin(np.abs(yaws - yaw))])


def grasp_height(vertices: np.ndarray, cfg: ExpertConfig) -> float:
    """TCP height at which to close on a prop: mid-way up a low prop (at most 25 mm up),
    and never so low that the palm comes within ``cfg.palm_clearance`` of a tall prop's top
    (pressed down by the palm, a standing prop topples or jams the fingers)."""
    low, high = float(vertices[:, 2].min()), float(vertices[:, 2].max())
    return max(min(high - 0.025, low + 0.025), low + 0.012,
               high - PALM_HEIGHT + cfg.palm_clearance, WORKSPACE_LOW[2] + 0.001)


def _yaw_rate(error: float, cfg: ExpertConfig) -> float:
    return float(np.clip(cfg.yaw_gain * error, -MAX_YAW_RATE, MAX_YAW_RATE)) / MAX_YAW_RATE


def _velocity(target: np.ndarray, tcp: np.ndarray, cfg: ExpertConfig) -> np.ndarray:
    target = np.clip(target, WORKSPACE_LOW, WORKSPACE_HIGH)
    return np.clip(cfg.gain * (target - tcp), -MAX_LINEAR_SPEED, MAX_LINEAR_SPEED) / \
        MAX_LINEAR_SPEED


def expert_action(scene: Scene, task: Task, cfg: ExpertConfig = ExpertConfig(),
                  rest_height: float = 0.0) -> np.ndarray:
    """The expert's action for the scene's current state (no memory between calls);
    ``rest_height``: a lifted object's centre height when the lift began."""
    if isinstance(task, LiftTask):
        target, wz, grip = _lift(scene, task, rest_height, cfg)
    else:
        target, wz, grip = _stack(scene, task, cfg)
    return np.array([*_velocity(target, scene.tcp_pos(), cfg), wz, grip], dtype=np.float32)


def _lift(scene: Scene, task: LiftTask, rest_height: float,
          cfg: ExpertConfig) -> tuple[np.ndarray, float, float]:
    """Grasp the object, then raise it straight up and hold it there."""
    held = scene.grasped_object()
    if held != task.target:
        return _grasp(scene, task.target, held, cfg)
    tcp = scene.tcp_pos()
    rise = rest_height + cfg.lift_clearance - scene.object_pos(task.target)[2]
    return np.array([tcp[0], tcp[1], tcp[2] + rise]), 0.0, CLOSE


def _stack(scene: Scene, task: StackTask, cfg: ExpertConfig) -> tuple[np.ndarray, float, float]:
    """Grasp TOP, carry it over BOTTOM, lower it on, let go and retreat upwards."""
    tcp, yaw, opening = scene.tcp_pos(), scene.tcp_yaw(), scene.opening()
    held = scene.grasped_object()
    top_v = scene.object_vertices(task.top)
    if is_stacked(scene, task, ignore_robot=True):
        # Release, then retreat upwards (stack-and-leave) once the fingers have let go and
        # stopped opening (wide open, or blocked by the bottom prop).
        opening_up = opening < 0.8 * MAX_OPENING and scene.opening_velocity() > 0.005
        target = tcp if held == task.top or opening_up else \
            np.array([tcp[0], tcp[1], float(top_v[:, 2].max()) + cfg.retreat_height])
        return target, 0.0, OPEN
    if held != task.top:
        return _grasp(scene, task.top, held, cfg)
    wz = 0.0
    bottom_v = scene.object_vertices(task.bottom)
    clearance = float(top_v[:, 2].min() - bottom_v[:, 2].max())
    # Centre of mass of TOP over the centre of BOTTOM's upper face: the stablest stack.
    bottom_triangles = scene.object_triangles(task.bottom)
    support = support_point(bottom_v, bottom_triangles, cfg)
    offset = support - scene.object_com(task.top)[:2]
    turn = ridge_yaw(bottom_triangles, yaw, cfg)
    turned = turn is None or abs(turn - yaw) < cfg.ridge_yaw_gate
    if turn is not None:
        wz = _yaw_rate(turn - yaw, cfg)
    # Where the TCP must go, kept inside the workspace (the best reachable placement).
    xy = np.clip(tcp[:2] + offset, WORKSPACE_LOW[:2], WORKSPACE_HIGH[:2])
    if np.linalg.norm(xy - tcp[:2]) > cfg.place_gate or not turned:
        travel_clearance = float(top_v[:, 2].min()) - _others_high(scene, task.top)
        lift = max(0.0, cfg.carry_clearance - travel_clearance)
        xy = xy if travel_clearance > 0.0 else tcp[:2]
        target = np.array([xy[0], xy[1], tcp[2] + lift])
    else:
        descend = max(clearance - cfg.place_clearance, 0.004)
        target = np.array([xy[0], xy[1], tcp[2] - descend])
    return target, wz, CLOSE


def _others_high(scene: Scene, name: str) -> float:
    """Highest point of every prop but ``name``: travel clears them all, not just a target."""
    return max(float(scene.object_vertices(n)[:, 2].max())
               for n in scene.object_names if n != name)


def _grasp(scene: Scene, name: str, held: str | None,
           cfg: ExpertConfig) -> tuple[np.ndarray, float, float]:
    """Travel above the props to the prop ``name``, turn to its grasp axis, descend, close
    (``held``: the prop the fingers hold now, if any)."""
    tcp, yaw, opening = scene.tcp_pos(), scene.tcp_yaw(), scene.opening()
    vertices = scene.object_vertices(name)
    plan = plan_grasp(vertices, scene.object_com(name), yaw, cfg)
    centre = np.clip(plan.centre, WORKSPACE_LOW[:2], WORKSPACE_HIGH[:2])
    grasp_z = grasp_height(vertices, cfg)
    hover_z = max(grasp_z + cfg.approach_height, float(vertices[:, 2].max()) + 0.03)
    travel_z = max(hover_z, _others_high(scene, name) + 0.03)
    yaw_err = plan.yaw - yaw
    xy_err = float(np.linalg.norm(centre - tcp[:2]))
    closing = opening < min(plan.width + 0.012, MAX_OPENING - 0.004)
    # Hysteresis from the state itself: a gripper already closing keeps closing nearby.
    scale = 2.5 if closing else 1.0
    at_grasp = (xy_err < cfg.xy_gate * scale and abs(yaw_err) < cfg.yaw_gate * scale
                and abs(tcp[2] - grasp_z) < cfg.z_gate * scale)
    missed = opening < 0.005 or held is not None
    wz = _yaw_rate(yaw_err, cfg)
    if at_grasp and not missed:
        return np.array([centre[0], centre[1], grasp_z]), wz, CLOSE
    aligned = xy_err < cfg.xy_gate and abs(yaw_err) < cfg.yaw_gate
    if closing:
        target = tcp  # wait for the fingers to open
    elif aligned:
        target = np.array([centre[0], centre[1], grasp_z])
    elif xy_err > 0.02:  # travel above every prop, rising first
        xy = centre if tcp[2] >= travel_z - 0.01 else tcp[:2]
        target = np.array([xy[0], xy[1], travel_z])
    else:
        target = np.array([centre[0], centre[1], hover_z])
    return target, wz, OPEN


@register_teacher("scripted")
class ScriptedExpert(Teacher):
    """Privileged scripted expert for any colour pair or lift (reads the simulator state)."""

    name = "scripted"
    trained_task = None

    def __init__(self, config: ExpertConfig | None = None) -> None:
        self.config = config or ExpertConfig()
        self._env: RGBStackingEnv | None = None
        self._task: Task = StackTask()

    def bind(self, env: RGBStackingEnv) -> None:
        self._env = env.unwrapped

    def reset(self, task: Task) -> None:
        self._task = task

    def act(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        if self._env is None or self._env.scene is None:
            raise RuntimeError("the scripted expert needs bind(env) and env.reset() before act()")
        return expert_action(self._env.scene, self._task, self.config, self._env.rest_height)
