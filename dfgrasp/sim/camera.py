"""RGB-D cameras: rendered colour, metric depth and the simulator's segmentation.

Offscreen rendering on the CPU needs ``MUJOCO_GL=egl`` (Mesa); ``dfgrasp/__init__.py`` sets it
before MuJoCo is imported. Frames use OpenCV's camera convention.

Speed (640x480, Mesa llvmpipe on 2 cores): ``mujoco.Renderer`` took 200 to 270 ms for the three
views because it renders every view three times (colour, depth, segmentation) into a 4x
multisampled buffer and resolves each one. Here each view takes two passes into a buffer
without multisampling: a lit colour pass, and a flat ID-colour pass whose colour buffer is
the segmentation and whose depth buffer is the depth, read back together. Three views take
about 45 ms. Multisampling would also blend depths and IDs across object edges, which a real
depth sensor does not do.
"""

from __future__ import annotations

import os
from typing import Annotated

import mujoco
import numpy as np
from pydantic import Field

from dfgrasp.sim import names
from dfgrasp.sim.scene import Scene
from dfgrasp.types import CameraFrame, CameraIntrinsics

# MuJoCo cameras look along -z with y up; OpenCV's look along +z with y down.
_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])
_NO_RETURN_FRACTION = 0.99  # depth beyond this share of the far plane: the ray hit nothing


def intrinsics(model: mujoco.MjModel, camera: int, width: int, height: int) -> CameraIntrinsics:
    """Pinhole intrinsics from the camera's vertical field of view (square pixels).

    The principal point is the image centre in pixel-centre coordinates: pixel (u, v) covers
    [u - 0.5, u + 0.5], so the centre of a W-wide image is at (W - 1) / 2.
    """
    fovy = np.deg2rad(model.cam_fovy[camera])
    f = 0.5 * height / np.tan(0.5 * fovy)
    return CameraIntrinsics(width, height, f, f, (width - 1) / 2, (height - 1) / 2)


def cam_to_world(data: mujoco.MjData, camera: int) -> np.ndarray:
    """(4, 4) pose of the OpenCV camera frame in the world."""
    out = np.eye(4)
    out[:3, :3] = data.cam_xmat[camera].reshape(3, 3) @ _MJ_TO_CV
    out[:3, 3] = data.cam_xpos[camera]
    return out


def _gl_context_class() -> type:
    """The offscreen GL context class for this machine.

    MuJoCo picks its backend from MUJOCO_GL when it is first imported and falls back to GLFW,
    which cannot open a context without a display; asking for EGL explicitly covers a MuJoCo
    imported before dfgrasp set the variable.
    """
    if not os.environ.get("DISPLAY") and os.environ.get("MUJOCO_GL", "").lower() == "egl":
        from mujoco.egl import GLContext

        return GLContext
    from mujoco.rendering.classic.gl_context import GLContext

    return GLContext


# Every scene's offscreen buffer (``<visual><global offwidth offheight>`` in dfgrasp/mjcf/scenes):
# the largest image a camera renders. Settings check their sizes against it before any work.
MAX_WIDTH_PX, MAX_HEIGHT_PX = 1280, 960
ImageWidth = Annotated[int, Field(ge=1, le=MAX_WIDTH_PX)]
ImageHeight = Annotated[int, Field(ge=1, le=MAX_HEIGHT_PX)]


class Cameras:
    """Renders the scene's cameras; one GL context per scene, reused for every view."""

    def __init__(self, scene: Scene, width: int = 640, height: int = 480,
                 shadows: bool = False) -> None:
        m = scene.model
        if width > m.vis.global_.offwidth or height > m.vis.global_.offheight:
            raise ValueError(
                f"{width}x{height} exceeds the scene's offscreen buffer "
                f"{m.vis.global_.offwidth}x{m.vis.global_.offheight} (<visual><global offwidth>)"
            )
        self.scene = scene
        self.width, self.height = width, height
        self.shadows = shadows  # shadows cost 3 to 4x the colour pass; depth never needs them
        self._gl = _gl_context_class()(width, height)
        self._gl.make_current()
        # The context reads the sample count when it is created; the model is left as it was.
        samples = m.vis.quality.offsamples
        m.vis.quality.offsamples = 0
        try:
            self._con = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100)
        finally:
            m.vis.quality.offsamples = samples
        # Reversed z into a float buffer keeps millimetre precision over the whole range.
        self._con.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self._con)
        self._scn = mujoco.MjvScene(m, maxgeom=max(1000, 2 * m.ngeom))
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), np.uint8)
        self._ids = np.empty((height, width, 3), np.uint8)
        self._depth = np.empty((height, width), np.float32)

    def close(self) -> None:
        if self._gl is not None:
            with self._gl.as_current():
                self._con.free()
            self._gl.free()
            self._gl = None

    def __enter__(self) -> Cameras:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _metric_depth(self, raw: np.ndarray) -> np.ndarray:
        """Reversed-z buffer values (1 at near, 0 at far) -> (H, W) float32 z depth in metres."""
        m = self.scene.model
        near = np.float32(m.vis.map.znear * m.stat.extent)
        far = np.float32(m.vis.map.zfar * m.stat.extent)
        # glFrustum's coefficients in float32 as the GPU has them, transformed for reversed z;
        # the division needs float64 to stay exact at millimetres.
        c = np.float32(-0.5) * (-(far + near) / (far - near)) - np.float32(0.5)
        d = np.float32(-0.5) * (-(np.float32(2) * far * near) / (far - near))
        depth = (float(d) / (raw.astype(np.float64) + float(c))).astype(np.float32)
        depth[depth >= _NO_RETURN_FRACTION * far] = 0.0
        return depth

    def _item_lut(self) -> np.ndarray:
        """(ngeom + 1,) rendered segment id + 1 -> produce item index (0 = not produce)."""
        scn = self._scn
        lut = np.zeros(scn.ngeom + 1, dtype=np.int32)
        for g in scn.geoms[: scn.ngeom]:
            if g.segid >= 0 and g.objtype == int(mujoco.mjtObj.mjOBJ_GEOM):
                lut[g.segid + 1] = self.scene.geom_item[g.objid]
        return lut

    def frame(self, name: str) -> CameraFrame:
        m, d = self.scene.model, self.scene.data
        cam = names.lookup(m, mujoco.mjtObj.mjOBJ_CAMERA, name)
        self._gl.make_current()
        self._cam.fixedcamid = cam
        scn, flags = self._scn, self._scn.flags
        mujoco.mjv_updateScene(m, d, self._opt, None, self._cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.shadows
        mujoco.mjr_render(self._rect, scn, self._con)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._con)
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = True
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = True
        mujoco.mjr_render(self._rect, scn, self._con)
        mujoco.mjr_readPixels(self._ids, self._depth, self._rect, self._con)
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = False
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = False
        # OpenGL's rows run bottom-up.
        ids = self._ids[::-1].astype(np.int32)
        segid = ids[..., 0] | (ids[..., 1] << 8) | (ids[..., 2] << 16)
        return CameraFrame(
            name=name,
            rgb=self._rgb[::-1].copy(),
            depth_m=self._metric_depth(self._depth[::-1]),
            segmentation=self._item_lut()[np.minimum(segid, scn.ngeom)],
            intrinsics=intrinsics(m, cam, self.width, self.height),
            cam_to_world=cam_to_world(d, cam),
        )

    def frames(self, views: tuple[str, ...] = names.CAMERAS) -> tuple[CameraFrame, ...]:
        return tuple(self.frame(v) for v in views)
