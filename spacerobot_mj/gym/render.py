"""Offscreen frames of the live simulation for ``render_mode="rgb_array"``: 640x480 RGB on the CPU (EGL).

The same view as the run's video (:class:`spacerobot_mj.runlog.video.VideoRecorder`): the collision geoms
(group 3: the plug and the hole) drawn, shadows off and no offscreen multisampling, which bring a CPU frame from
~35 ms to ~1.5 ms; without the H.264 encoder, which an environment does not need.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported (as spacerobot_mj.runlog.video does)

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["DRAWN_GROUPS", "FrameRenderer"]

#: the video's groups (spacerobot_mj.runlog.video.DRAWN_GROUPS; not imported: that loads the MCAP/H.264 stack)
DRAWN_GROUPS = (0, 1, 2, 3)


class FrameRenderer:
    """Renders a model camera of any MjData of one model structure as ``(height, width, 3)`` uint8 frames.

    Args:
        model: a compiled model (its ``<visual><global offwidth offheight/>`` covers 640x480).
        width, height: frame size [px].
        camera: an MJCF camera ("tracking" follows the carrier; "hole_closeup").
    """

    def __init__(self, model: mujoco.MjModel, width: int = 640, height: int = 480, camera: str = "tracking"):
        self.camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if self.camera_id < 0:
            names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
            raise KeyError(f"no camera named {camera!r} in the model; it has: {', '.join(n or '?' for n in names)}")
        self._option = mujoco.MjvOption()
        for group in DRAWN_GROUPS:
            self._option.geomgroup[group] = 1
        offsamples = model.vis.quality.offsamples
        model.vis.quality.offsamples = 0  # read once, when the GL context is made
        try:
            self._renderer = mujoco.Renderer(model, height=int(height), width=int(width))
        finally:
            model.vis.quality.offsamples = offsamples

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """The camera image of ``data`` (its forward pass current) as an ``(height, width, 3)`` uint8 array."""
        r = self._renderer
        r.update_scene(data, camera=self.camera_id, scene_option=self._option)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        return r.render()

    def close(self) -> None:
        self._renderer.close()
