"""Offscreen RGB rendering of several cameras in one pass.

Each camera is drawn into its own viewport of one framebuffer, and the pixels are read back
once: with a software renderer, the read-back (a pipeline flush) costs more than drawing a
64x64 view, so one read for all cameras instead of one each is the main saving.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco import gl_context


class MultiCameraRenderer:
    """Renders RGB images of fixed cameras side by side and splits them per camera."""

    def __init__(self, model: mujoco.MjModel, cameras: tuple[str, ...], size: int) -> None:
        self.cameras = cameras
        self.size = size
        width = size * len(cameras)
        if width > model.vis.global_.offwidth or size > model.vis.global_.offheight:
            raise ValueError(
                f"{len(cameras)} cameras at {size} px need an offscreen buffer of "
                f"{width}x{size}; the model has {model.vis.global_.offwidth}x"
                f"{model.vis.global_.offheight}"
            )
        self._gl = gl_context.GLContext(width, size)
        self._gl.make_current()
        self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=1000)
        self._option = mujoco.MjvOption()
        self._perturb = mujoco.MjvPerturb()
        self._cams = []
        for name in cameras:
            cam = mujoco.MjvCamera()
            cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
            cam.fixedcamid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
            if cam.fixedcamid < 0:
                raise ValueError(f"unknown camera {name!r}")
            self._cams.append(cam)
        self._viewports = [mujoco.MjrRect(i * size, 0, size, size) for i in range(len(cameras))]
        self._full = mujoco.MjrRect(0, 0, width, size)
        self._pixels = np.empty((size, width, 3), dtype=np.uint8)
        self._model = model

    def render(self, data: mujoco.MjData, hidden_group: int | None = None) -> dict[str, np.ndarray]:
        """RGB images, uint8 (H, W, 3) per camera (without the geoms of ``hidden_group``)."""
        shown = self._option.geomgroup.copy()
        if hidden_group is not None:
            self._option.geomgroup[hidden_group] = 0
        try:
            image = self._draw(data)
        finally:
            self._option.geomgroup[:] = shown
        s = self.size
        return {name: image[:, i * s:(i + 1) * s].copy() for i, name in enumerate(self.cameras)}

    def segmentation(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        """Geom id per pixel, int32 (H, W) per camera; -1 where no geom is seen."""
        flags = self._scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        try:
            image = self._draw(data).astype(np.int32)
        finally:
            flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 0
        # Pixel colour encodes 1 + the index of the drawn mjvGeom; map those to model geoms.
        segid = image[..., 0] + (image[..., 1] << 8) + (image[..., 2] << 16)
        geoms = self._scene.geoms[: self._scene.ngeom]
        lookup = np.full(self._scene.ngeom + 1, -1, dtype=np.int32)
        for i, g in enumerate(geoms):
            if g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lookup[i + 1] = g.objid
        ids = lookup[np.clip(segid, 0, self._scene.ngeom)]
        s = self.size
        return {name: ids[:, i * s:(i + 1) * s].copy() for i, name in enumerate(self.cameras)}

    def _draw(self, data: mujoco.MjData) -> np.ndarray:
        self._gl.make_current()
        for cam, viewport in zip(self._cams, self._viewports, strict=True):
            mujoco.mjv_updateScene(self._model, data, self._option, self._perturb, cam,
                                   mujoco.mjtCatBit.mjCAT_ALL, self._scene)
            mujoco.mjr_render(viewport, self._scene, self._context)
        mujoco.mjr_readPixels(self._pixels, None, self._full, self._context)
        return self._pixels[::-1]

    def close(self) -> None:
        if self._gl is not None:
            self._gl.make_current()
            self._context.free()
            self._gl.free()
            self._gl = None
