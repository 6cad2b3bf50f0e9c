"""What the views of a run draw, and offscreen frames of a model camera on the CPU (Mesa llvmpipe through EGL).

:data:`DRAWN_GROUPS` are the geom groups every view draws: the video (:mod:`spacerobot_mj.output.video`), the
Foxglove scene (:mod:`spacerobot_mj.output.scene`) and the Gymnasium environment's ``render()``. :class:`Camera`
renders a model camera for the video and the environment alike: the drawn groups only, shadows off after each
``update_scene`` and no offscreen multisampling, which bring 640x480 from ~35 ms to ~1.5 ms per frame (measured:
docs/benchmarks.md). It imports MuJoCo alone (no encoder, no MCAP).

The OpenGL context is chosen when a camera is made, not when MuJoCo is imported: ``MUJOCO_GL`` if set
(``egl``, ``osmesa``, ``glfw``), else ``egl`` (offscreen on the CPU, no display needed), which is then also set in
the environment for what the process renders later. Nothing is set on import.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

__all__ = ["DRAWN_GROUPS", "Camera"]

#: The geom groups drawn: visual (2) and collision (3), the MJCF's default classes (models/space_robot). MuJoCo
#: hides group 3 by default, and the plug and the hole are collision-only geoms.
DRAWN_GROUPS = (2, 3)


class Camera:
    """Renders a model camera of any MjData of one model structure as ``(height, width, 3)`` uint8 RGB frames.

    Args:
        model: the compiled model; its ``<visual><global offwidth offheight/>`` must cover the frame size.
        width, height: frame size [px].
        camera: an MJCF camera ("tracking" follows the carrier; "hole_closeup").
    """

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480, camera: str = "tracking"):
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera_id < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise KeyError(f"no camera named {camera!r} in the model; it has: {', '.join(n or '?' for n in names)}")
        self.option = mujoco.MjvOption()
        self.option.geomgroup[:] = 0
        for group in DRAWN_GROUPS:
            self.option.geomgroup[group] = 1
        self.width, self.height = int(width), int(height)
        if self.width > model.vis.global_.offwidth or self.height > model.vis.global_.offheight:
            raise ValueError(
                f"frame {self.width}x{self.height} exceeds the model's offscreen buffer "
                f"{model.vis.global_.offwidth}x{model.vis.global_.offheight} (<visual><global offwidth offheight/>)"
            )
        self._gl = gl_context(self.width, self.height)
        self._gl.make_current()
        # No multisampling in the offscreen buffer (read once, when the context is made); restored after.
        offsamples = model.vis.quality.offsamples
        model.vis.quality.offsamples = 0
        try:
            self._context = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150.value)
        finally:
            model.vis.quality.offsamples = offsamples
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._context)
        self._scene = mujoco.MjvScene(model, maxgeom=10000)
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.camera_id
        self._perturb = mujoco.MjvPerturb()
        self._model = model
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """The camera image of ``data`` (its forward pass current) as an ``(height, width, 3)`` uint8 array."""
        self._gl.make_current()
        scene = self._scene
        mujoco.mjv_updateScene(self._model, data, self.option, self._perturb, self._cam,
                               mujoco.mjtCatBit.mjCAT_ALL.value, scene)  # fmt: skip
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        mujoco.mjr_render(self._rect, scene, self._context)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._context)
        return np.flipud(self._rgb).copy()  # OpenGL's rows run bottom-up

    def close(self) -> None:
        """Free the context (idempotent)."""
        gl = getattr(self, "_gl", None)
        if gl is not None:
            self._gl = None
            self._context.free()
            gl.free()


def gl_context(width: int, height: int):
    """An OpenGL context for offscreen rendering (see the module docstring)."""
    backend = os.environ.setdefault("MUJOCO_GL", "egl").lower()
    try:
        if backend == "egl":
            from mujoco.egl import GLContext
        elif backend == "osmesa":
            from mujoco.osmesa import GLContext
        else:
            from mujoco.glfw import GLContext
        return GLContext(width, height)
    except Exception as err:
        raise RuntimeError(
            f"offscreen rendering needs an OpenGL context; MUJOCO_GL={backend} failed ({type(err).__name__}: {err}); "
            "on a headless machine use MUJOCO_GL=egl (Mesa's llvmpipe renders on the CPU)"
        ) from err
