"""A compiled RGB-stacking scene: physics, named handles, contacts, rendering."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
from dm_control import mjcf

from de_distill.sim.arena import (
    CAMERA_NAMES,
    FOREGROUND_GROUP,
    MAX_OPENING,
    SceneLayout,
    build_scene,
)
from de_distill.sim.rendering import MultiCameraRenderer

BACKGROUND_LABEL = 0
"""Label of pixels that belong to no prop in segmentation maps."""
GRIPPER_LABEL = 255
"""Label of the gripper's pixels in foreground maps (props are 1, 2, ...)."""


class Scene:
    """One compiled scene layout with fast accessors on the raw MuJoCo model and data."""

    def __init__(self, layout: SceneLayout, image_size: int = 64) -> None:
        self.layout = layout
        self.image_size = image_size
        self._physics = mjcf.Physics.from_mjcf_model(build_scene(layout))
        self.model: mujoco.MjModel = self._physics.model.ptr
        self.data: mujoco.MjData = self._physics.data.ptr
        m = self.model

        def idx(kind: mujoco.mjtObj, name: str) -> int:
            i = mujoco.mj_name2id(m, kind, name)
            if i < 0:
                raise KeyError(name)
            return i

        self.object_names: tuple[str, ...] = tuple(name for name, _ in layout.objects)
        self.hand_body = idx(mujoco.mjtObj.mjOBJ_BODY, "hand")
        self.mocap = m.body_mocapid[idx(mujoco.mjtObj.mjOBJ_BODY, "hand_mocap")]
        self.tcp_site = idx(mujoco.mjtObj.mjOBJ_SITE, "tcp")
        joints = [idx(mujoco.mjtObj.mjOBJ_JOINT, f"finger_{s}") for s in ("left", "right")]
        self.finger_qpos = np.array([m.jnt_qposadr[j] for j in joints])
        self.finger_dof = np.array([m.jnt_dofadr[j] for j in joints])
        self.pad_geoms = (idx(mujoco.mjtObj.mjOBJ_GEOM, "pad_left"),
                          idx(mujoco.mjtObj.mjOBJ_GEOM, "pad_right"))
        self.robot_geoms = frozenset(
            g for g in range(m.ngeom) if m.geom_bodyid[g] != 0
            and mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.body_rootid[m.geom_bodyid[g]])
            == "hand"
        )
        self.basket_geoms = frozenset(g for g in range(m.ngeom) if m.geom_bodyid[g] == 0)
        self.object_geom = {
            n: idx(mujoco.mjtObj.mjOBJ_GEOM, f"{n}_geom") for n in self.object_names
        }
        self.object_body = {n: idx(mujoco.mjtObj.mjOBJ_BODY, n) for n in self.object_names}
        self.object_qpos = {
            n: m.jnt_qposadr[idx(mujoco.mjtObj.mjOBJ_JOINT, f"{n}_free")] for n in self.object_names
        }
        self.object_dof = {
            n: m.jnt_dofadr[idx(mujoco.mjtObj.mjOBJ_JOINT, f"{n}_free")] for n in self.object_names
        }
        self._mesh_vertices = {
            n: m.mesh_vert[m.mesh_vertadr[mid]: m.mesh_vertadr[mid] + m.mesh_vertnum[mid]].copy()
            for n in self.object_names
            for mid in [m.geom_dataid[self.object_geom[n]]]
        }
        self._mesh_faces = {
            n: m.mesh_face[m.mesh_faceadr[mid]: m.mesh_faceadr[mid] + m.mesh_facenum[mid]].copy()
            for n in self.object_names
            for mid in [m.geom_dataid[self.object_geom[n]]]
        }
        # Segmentation label per geom id (+1 so that "no geom" (-1) maps to index 0).
        self._geom_label = np.zeros(m.ngeom + 1, dtype=np.uint8)
        for k, n in enumerate(self.object_names):
            self._geom_label[self.object_geom[n] + 1] = k + 1
        self._foreground_label = self._geom_label.copy()
        self._foreground_label[np.array(sorted(self.robot_geoms), dtype=int) + 1] = GRIPPER_LABEL
        self._renderers: dict[tuple[str, ...], MultiCameraRenderer] = {}
        mujoco.mj_forward(m, self.data)

    # --- gripper -----------------------------------------------------------------------
    def tcp_pos(self) -> np.ndarray:
        return self.data.site_xpos[self.tcp_site].copy()

    def tcp_yaw(self) -> float:
        rot = self.data.xmat[self.hand_body]
        return float(np.arctan2(rot[3], rot[0]))

    def opening(self) -> float:
        """Distance between the finger pads (m)."""
        return float(MAX_OPENING - self.data.qpos[self.finger_qpos].sum())

    def opening_velocity(self) -> float:
        return float(-self.data.qvel[self.finger_dof].sum())

    def mocap_pose(self) -> tuple[np.ndarray, float]:
        quat = self.data.mocap_quat[self.mocap]
        yaw = 2.0 * np.arctan2(quat[3], quat[0])
        return self.data.mocap_pos[self.mocap].copy(), float(np.arctan2(np.sin(yaw), np.cos(yaw)))

    def set_mocap_pose(self, pos: np.ndarray, yaw: float) -> None:
        self.data.mocap_pos[self.mocap] = pos
        self.data.mocap_quat[self.mocap] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]

    def set_hand_pose(self, pos: np.ndarray, yaw: float) -> None:
        """Teleport hand and mocap target (TCP at ``pos``) — for resets and tests."""
        self.set_mocap_pose(pos, yaw)
        adr = self.model.jnt_qposadr[self.model.body_jntadr[self.hand_body]]
        self.data.qpos[adr: adr + 3] = pos
        self.data.qpos[adr + 3: adr + 7] = self.data.mocap_quat[self.mocap]
        self.data.qvel[self.model.body_dofadr[self.hand_body]:][:6] = 0.0

    # --- props -------------------------------------------------------------------------
    def object_pos(self, name: str) -> np.ndarray:
        return self.data.xpos[self.object_body[name]].copy()

    def object_com(self, name: str) -> np.ndarray:
        """The prop's centre of mass in world coordinates."""
        return self.data.geom_xpos[self.object_geom[name]].copy()

    def object_vertices(self, name: str) -> np.ndarray:
        """The prop's convex-hull vertices in world coordinates, shape (N, 3)."""
        g = self.object_geom[name]
        return self._mesh_vertices[name] @ self.data.geom_xmat[g].reshape(3, 3).T + \
            self.data.geom_xpos[g]

    def object_triangles(self, name: str) -> np.ndarray:
        """The prop's surface triangles in world coordinates, shape (F, 3 corners, 3)."""
        return self.object_vertices(name)[self._mesh_faces[name]]

    def set_object_pose(self, name: str, pos: np.ndarray, quat: np.ndarray) -> None:
        adr = self.object_qpos[name]
        self.data.qpos[adr: adr + 3] = pos
        self.data.qpos[adr + 3: adr + 7] = quat
        self.data.qvel[self.object_dof[name]: self.object_dof[name] + 6] = 0.0

    def object_speed(self, name: str) -> float:
        dof = self.object_dof[name]
        return float(np.linalg.norm(self.data.qvel[dof: dof + 6]))

    # --- contacts ----------------------------------------------------------------------
    def _contacts(self, geoms: frozenset[int] | set[int],
                  others: frozenset[int] | set[int] | None = None) -> Iterator[tuple[int, bool]]:
        """The active contacts between a geom of ``geoms`` and one of ``others`` (None: any
        geom not in ``geoms``): each contact's index and whether its second geom is the one
        of ``geoms``."""
        contact = self.data.contact
        for i in range(self.data.ncon):
            a, b = contact.geom1[i], contact.geom2[i]
            if a in geoms and b not in geoms and (others is None or b in others):
                yield i, False
            elif b in geoms and a not in geoms and (others is None or a in others):
                yield i, True

    def touching(self, geom: int, others: frozenset[int] | set[int]) -> bool:
        """Whether ``geom`` is in contact with any geom of ``others``."""
        return next(self._contacts({geom}, others), None) is not None

    def hand_load(self) -> np.ndarray:
        """The net contact force on the hand from everything else, world frame (N): what a
        wrist force-torque sensor reads - a held prop's weight, a push against a tower."""
        total, wrench = np.zeros(3), np.zeros(6)
        for i, hand_second in self._contacts(self.robot_geoms):
            mujoco.mj_contactForce(self.model, self.data, i, wrench)  # on geom2, contact frame
            on_second = self.data.contact.frame[i].reshape(3, 3).T @ wrench[:3]
            total += on_second if hand_second else -on_second
        return total

    def grasped_object(self) -> str | None:
        """The prop both finger pads touch, if any."""
        for name, geom in self.object_geom.items():
            if all(self.touching(pad, {geom}) for pad in self.pad_geoms):
                return name
        return None

    # --- state -------------------------------------------------------------------------
    def get_state(self) -> np.ndarray:
        """Full physics state: qpos, qvel, mocap pose and actuator controls."""
        d = self.data
        return np.concatenate([d.qpos, d.qvel, d.mocap_pos.ravel(), d.mocap_quat.ravel(), d.ctrl])

    def state_size(self) -> int:
        m = self.model
        return m.nq + m.nv + 7 * m.nmocap + m.nu

    def set_state(self, state: np.ndarray) -> None:
        m, d = self.model, self.data
        state = np.asarray(state, dtype=np.float64)
        if state.shape != (self.state_size(),):
            raise ValueError(
                f"physics state has shape {state.shape}, this scene needs ({self.state_size()},)"
            )
        sizes = [m.nq, m.nv, 3 * m.nmocap, 4 * m.nmocap, m.nu]
        parts = np.split(state, np.cumsum(sizes)[:-1])
        d.qpos[:], d.qvel[:] = parts[0], parts[1]
        d.mocap_pos[:] = parts[2].reshape(-1, 3)
        d.mocap_quat[:] = parts[3].reshape(-1, 4)
        d.ctrl[:] = parts[4]
        mujoco.mj_forward(m, d)

    # --- rendering ---------------------------------------------------------------------
    def _camera_renderer(self, cameras: tuple[str, ...]) -> MultiCameraRenderer:
        cameras = tuple(cameras)
        renderer = self._renderers.get(cameras)
        if renderer is None:
            renderer = MultiCameraRenderer(self.model, cameras, self.image_size)
            self._renderers[cameras] = renderer
        return renderer

    def render(self, cameras: tuple[str, ...] = CAMERA_NAMES) -> dict[str, np.ndarray]:
        """RGB images, uint8 (H, W, 3) per camera, rendered in one pass."""
        return self._camera_renderer(cameras).render(self.data)

    def segmentation(self, cameras: tuple[str, ...] = CAMERA_NAMES) -> dict[str, np.ndarray]:
        """Label maps, uint8 (H, W) per camera: 0 background, k+1 for ``object_names[k]``."""
        ids = self._camera_renderer(cameras).segmentation(self.data)
        return {cam: self._geom_label[g + 1] for cam, g in ids.items()}

    def foreground(self, cameras: tuple[str, ...] = CAMERA_NAMES) -> dict[str, np.ndarray]:
        """Foreground maps, uint8 (H, W) per camera: ``segmentation``'s labels, and
        ``GRIPPER_LABEL`` on the gripper; 0 on the basket, the ground and the sky."""
        ids = self._camera_renderer(cameras).segmentation(self.data)
        return {cam: self._foreground_label[g + 1] for cam, g in ids.items()}

    def render_empty(self, cameras: tuple[str, ...] = CAMERA_NAMES) -> dict[str, np.ndarray]:
        """RGB images of the empty workspace (props and gripper hidden): what a camera sees
        before anything is put in front of it."""
        return self._camera_renderer(cameras).render(self.data, hidden_group=FOREGROUND_GROUP)

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()
