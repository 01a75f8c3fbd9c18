import mujoco
import numpy as np
import pytest

from de_distill.sim import RGBStackingEnv, StackTask
from de_distill.sim.arena import MAX_OPENING, PALM_HEIGHT
from de_distill.sim.task import is_stacked
from de_distill.teachers import ExpertConfig, ScriptedExpert, expert_action, make_teacher
from de_distill.teachers.rollout import run_episode
from de_distill.teachers.scripted import (
    CLOSE,
    OPEN,
    gentle_slope,
    grasp_height,
    plan_grasp,
    ridge_yaw,
    support_point,
)
from tests.sim.helpers import park_hand, place, settle, stacked_cubes

CUBE = np.array([[x, y, z] for x in (-0.025, 0.025) for y in (-0.025, 0.025)
                 for z in (0.05, 0.1)])


def _yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)])


def _rotated(vertices: np.ndarray, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return vertices @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]).T


@pytest.mark.parametrize("current,expected", [(0.3, 0.0), (-0.6, 0.0), (1.2, np.pi / 2),
                                              (-1.2, -np.pi / 2)])
def test_cube_grasp_axis_nearest_current_yaw(current, expected):
    plan = plan_grasp(CUBE, CUBE.mean(0), current, ExpertConfig())
    assert plan.yaw == pytest.approx(expected, abs=0.02)
    assert plan.width == pytest.approx(0.05, abs=1e-3)
    np.testing.assert_allclose(plan.centre, [0, 0], atol=1e-6)


def test_rectangle_grasps_across_its_narrow_side():
    box = CUBE * np.array([0.8, 2.0, 1.0])  # 40 mm x 100 mm
    for yaw in (0.0, 0.7, -1.3):
        plan = plan_grasp(_rotated(box, 0.4), box.mean(0), yaw, ExpertConfig())
        assert plan.width == pytest.approx(0.04, abs=1e-3)
        assert plan.yaw == pytest.approx(0.4, abs=0.02)


def _prism_triangles() -> tuple[np.ndarray, np.ndarray]:
    """A prism along y whose top is a ridge at x = 0 between a 40-degree slope (+x side)
    and a 70-degree one (-x side), outward-facing triangles."""
    h = 0.06
    left, right = -h / np.tan(np.radians(70)), h / np.tan(np.radians(40))
    section = [np.array([left, 0.0]), np.array([right, 0.0]), np.array([0.0, h])]
    corner = {(i, y): np.array([section[i][0], y, section[i][1]])
              for i in range(3) for y in (-0.03, 0.03)}
    quads = [(0, 1), (1, 2), (2, 0)]  # bottom, gentle slope, steep slope
    triangles = []
    for a, b in quads:  # the section runs counter-clockwise in x-z: outward normals
        p, q, r, t = corner[a, 0.03], corner[b, 0.03], corner[b, -0.03], corner[a, -0.03]
        triangles += [[p, q, r], [p, r, t]]
    triangles += [[corner[0, -0.03], corner[1, -0.03], corner[2, -0.03]],
                  [corner[0, 0.03], corner[2, 0.03], corner[1, 0.03]]]
    triangles = np.array(triangles)
    return np.unique(triangles.reshape(-1, 3), axis=0), triangles


def test_support_point_is_the_top_face_centre_of_a_level_prop():
    cube = _rotated(CUBE, 0.3) + [0.5, 0.1, 0.0]
    top = cube[cube[:, 2] > 0.09]  # corners (-,-), (-,+), (+,-), (+,+)
    triangles = np.array([top[[0, 3, 1]], top[[0, 2, 3]], cube[[0, 1, 2]]])  # top + a side
    np.testing.assert_allclose(support_point(cube, triangles, ExpertConfig()), [0.5, 0.1],
                               atol=1e-9)


def test_support_point_leans_towards_the_gentler_slope_of_a_ridge():
    vertices, triangles = _prism_triangles()
    gentle_centre_x = (0.0 + 0.06 / np.tan(np.radians(40))) / 2
    ridge = support_point(vertices, triangles, ExpertConfig(slope_bias=0.0))
    np.testing.assert_allclose(ridge, [0.0, 0.0], atol=1e-9)
    biased = support_point(vertices, triangles, ExpertConfig(slope_bias=0.5))
    np.testing.assert_allclose(biased, [gentle_centre_x / 2, 0.0], atol=1e-9)


@pytest.mark.parametrize("prism_yaw,yaw,expected", [
    (0.0, 0.1, np.pi / 4), (0.0, -0.2, -np.pi / 4), (0.0, 1.5, np.pi / 4),
    (0.3, 0.1, 0.3 - np.pi / 4), (0.3, 1.5, 0.3 + np.pi / 4),
])
def test_ridge_yaw_turns_the_carried_sides_45_degrees_off_the_ridge(prism_yaw, yaw, expected):
    _, triangles = _prism_triangles()  # ridge along y, turned by prism_yaw
    turned = _rotated(triangles.reshape(-1, 3), prism_yaw).reshape(triangles.shape)
    assert ridge_yaw(turned, yaw, ExpertConfig()) == pytest.approx(expected, abs=1e-9)


def test_ridge_yaw_is_none_for_a_level_top():
    cube = _rotated(CUBE, 0.3)
    top = cube[cube[:, 2] > 0.09]
    assert ridge_yaw(np.array([top[[0, 3, 1]], top[[0, 2, 3]]]), 0.0, ExpertConfig()) is None


def _box(low: float, high: float, half_x: float = 0.025, half_y: float = 0.025) -> np.ndarray:
    return np.array([[x, y, z] for x in (-half_x, half_x) for y in (-half_y, half_y)
                     for z in (low, high)])


def test_grasp_height_is_mid_way_up_a_low_prop():
    cube = _box(0.05, 0.10)
    assert grasp_height(cube, ExpertConfig()) == pytest.approx(0.075)


@pytest.mark.parametrize("height", [0.08, 0.15])
def test_grasp_height_keeps_the_palm_clear_of_a_tall_props_top(height):
    """A standing prop taller than the fingers (set3's r6: 150 mm) is grasped below the palm,
    not pressed down by it."""
    cfg = ExpertConfig()
    tall = _box(0.05, 0.05 + height, 0.0145, 0.0145)
    palm = grasp_height(tall, cfg) + PALM_HEIGHT
    assert palm >= tall[:, 2].max() + cfg.palm_clearance - 1e-9
    assert grasp_height(tall, cfg) > tall[:, 2].min()


def _released_stack(opening: float, opening_speed: float):
    """Red stacked on blue, the empty hand just above it, fingers at ``opening`` (m) and
    opening at ``opening_speed`` (m/s)."""
    env = RGBStackingEnv(object_set="cubes", render_images=False)
    env.reset(seed=0)
    stacked_cubes(env, "red", "blue")
    park_hand(env, (0.6, 0.0, 0.2))
    scene = env.scene
    scene.data.qpos[scene.finger_qpos] = (MAX_OPENING - opening) / 2
    scene.data.qvel[scene.finger_dof] = -opening_speed / 2
    mujoco.mj_forward(scene.model, scene.data)
    assert scene.opening() == pytest.approx(opening) and scene.grasped_object() is None
    assert is_stacked(scene, StackTask("red", "blue"), ignore_robot=True)
    return scene


@pytest.mark.parametrize("opening,speed,retreats", [
    (MAX_OPENING, 0.0, True),  # wide open
    (0.05, 0.0, True),  # blocked by the bottom prop: stopped opening short of wide open
    (0.05, 0.05, False),  # still opening: wait, or the fingers drag the top prop along
])
def test_expert_retreats_once_the_fingers_stop_opening(opening, speed, retreats):
    action = expert_action(_released_stack(opening, speed), StackTask("red", "blue"))
    assert action[4] == OPEN
    np.testing.assert_allclose(action[:2], 0.0, atol=1e-6)
    assert action[2] > 0.5 if retreats else action[2] == pytest.approx(0.0, abs=1e-6)


def _held_over_a_ridge(yaw_offset: float):
    """Red held between the fingers over a blue cube tipped 30 degrees onto an edge (its top a
    ridge between a 30- and a 60-degree slope), red's centre over the expert's support point,
    the wrist ``yaw_offset`` (rad) off the yaw that turns red's sides across the ridge."""
    env = RGBStackingEnv(object_set="cubes", render_images=False)
    env.reset(seed=0)
    scene, cfg = env.scene, ExpertConfig()
    tilt = np.radians(30)
    place(env, "blue", (0.6, 0.0, 0.09), (np.cos(tilt / 2), np.sin(tilt / 2), 0.0, 0.0))
    place(env, "green", (0.6, -0.12, 0.0748))
    mujoco.mj_kinematics(scene.model, scene.data)
    triangles = scene.object_triangles("blue")
    turn = ridge_yaw(triangles, 0.0, cfg)
    yaw = turn - np.sign(turn) * yaw_offset
    support = support_point(scene.object_vertices("blue"), triangles, cfg)
    tcp = (*support, float(scene.object_vertices("blue")[:, 2].max()) + 0.045)
    park_hand(env, tcp, yaw)
    place(env, "red", tcp, _yaw_quat(yaw))
    scene.data.qpos[scene.finger_qpos] = (MAX_OPENING - 0.049) / 2  # 0.5 mm into each side
    mujoco.mj_forward(scene.model, scene.data)
    assert gentle_slope(triangles) is not None and scene.grasped_object() == "red"
    return scene, turn, yaw


def test_expert_turns_a_carried_prop_before_lowering_it_onto_a_ridge():
    scene, turn, yaw = _held_over_a_ridge(0.3)
    action = expert_action(scene, StackTask("red", "blue"))
    assert action[4] == CLOSE and action[2] >= 0.0  # holds its height while it turns
    assert np.sign(action[3]) == np.sign(turn - yaw) != 0
    scene, _, _ = _held_over_a_ridge(0.0)
    action = expert_action(scene, StackTask("red", "blue"))
    assert action[4] == CLOSE and action[2] < -0.1  # turned: lowers onto the ridge


def _hard_layouts(object_set: str, is_hard, count: int) -> list[int]:
    """The first ``count`` seeds from 0 whose settled layout ``is_hard(scene)`` says is hard."""
    env = RGBStackingEnv(object_set=object_set, render_images=False)
    seeds = []
    for seed in range(400):
        env.reset(seed=seed)
        if is_hard(env.scene):
            seeds.append(seed)
            if len(seeds) == count:
                return seeds
    raise AssertionError(f"fewer than {count} hard layouts of {object_set} in seeds 0-399")


def _ridge_under_blue(scene) -> bool:
    return gentle_slope(scene.object_triangles("blue")) is not None


def _red_standing(scene) -> bool:
    z = scene.object_vertices("red")[:, 2]
    return z.max() - z.min() > 2 * PALM_HEIGHT  # set3's r6 (150 mm) on end, over the palm


@pytest.mark.parametrize("object_set,is_hard", [
    ("set2", _ridge_under_blue),  # red onto a tipped frustum's ridge: topples unless turned
    ("set3", _red_standing),  # the palm must stay clear of its top
])
def test_expert_stacks_hard_layouts_at_a_high_rate(object_set, is_hard):
    """A rate over several hard layouts with a margin: one episode's fate is chaotic (it
    differs between instruction sets), the expert's rate on such layouts is not."""
    env = RGBStackingEnv(object_set=object_set, render_images=False)
    expert = make_teacher("scripted")
    expert.bind(env)
    seeds = _hard_layouts(object_set, is_hard, 8)
    results = [run_episode(env, expert, seed=s, task=StackTask("red", "blue")) for s in seeds]
    assert sum(r.success for r in results) >= 6, (seeds, results)


def test_object_triangles_cover_the_prop_surface():
    env = RGBStackingEnv(object_set="cubes", render_images=False)
    env.reset(seed=0)
    triangles = env.scene.object_triangles("red")
    cross = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1).sum()
    assert area == pytest.approx(6 * 0.05 ** 2, rel=0.02)  # a 50 mm cube's surface
    level = cross[:, 2] / np.linalg.norm(cross, axis=1)
    assert level.max() == pytest.approx(1.0, abs=0.05)  # a settled cube has a level top


def test_labels_are_consistent_for_identical_looking_states():
    """A cube turned by 90 degrees looks the same: the expert must act the same."""
    actions = []
    for cube_yaw in (0.2, 0.2 + np.pi / 2):
        env = RGBStackingEnv(object_set="cubes", render_images=False)
        env.reset(seed=0)
        place(env, "red", (0.6, 0.0, 0.0748), _yaw_quat(cube_yaw))
        place(env, "blue", (0.6, 0.1, 0.0748))
        place(env, "green", (0.6, -0.1, 0.0748))
        park_hand(env, (0.62, 0.02, 0.2), yaw=0.1)
        settle(env, 0.2)
        actions.append(expert_action(env.scene, StackTask("red", "blue")))
    np.testing.assert_allclose(actions[0], actions[1], atol=1e-4)
    assert actions[0][3] > 0  # turns towards the cube face nearest its yaw (0.2 > 0.1)


def test_expert_is_a_function_of_the_state():
    env = RGBStackingEnv(object_set="set1", render_images=False)
    expert = ScriptedExpert()
    expert.bind(env)
    obs, _ = env.reset(seed=2)
    expert.reset(env.task)
    states, actions = [], []
    for _ in range(60):
        states.append(obs["physics"].copy())
        actions.append(expert.act(obs))
        obs, *_ = env.step(actions[-1])
    # Relabel the visited states in another environment instance, in reverse order.
    other = RGBStackingEnv(object_set="set1", render_images=False)
    other.reset(seed=2)
    for state, action in reversed(list(zip(states, actions, strict=True))):
        other.scene.set_state(state)
        np.testing.assert_allclose(expert_action(other.scene, env.task), action, atol=1e-6)


def test_expert_stacks_at_a_high_rate():
    """Pooled over sets and pairs with a margin: single episodes are chaotic across CPUs."""
    counts = {}
    for object_set, pair in [("cubes", "red-on-blue"), ("cubes", "green-on-red"),
                             ("set1", "red-on-blue"), ("set3", "red-on-blue")]:
        env = RGBStackingEnv(object_set=object_set, render_images=False)
        expert = make_teacher("scripted")
        expert.bind(env)
        counts[object_set, pair] = sum(
            run_episode(env, expert, seed=s, task=StackTask.parse(pair)).success
            for s in range(4))
    assert min(counts.values()) >= 2 and sum(counts.values()) >= 13, counts


def test_expert_needs_an_environment():
    with pytest.raises(RuntimeError, match="bind"):
        ScriptedExpert().act({})


def test_unknown_teacher_lists_choices():
    with pytest.raises(ValueError, match="choose from pretrained, scripted, lerobot:PATH"):
        make_teacher("nope")
