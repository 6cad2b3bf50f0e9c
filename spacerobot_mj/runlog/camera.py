"""What the views of a run draw, and offscreen frames of a model camera on the CPU (Mesa llvmpipe through EGL).

:data:`DRAWN_GROUPS` are the geom groups every view draws: the video (:mod:`spacerobot_mj.runlog.video`), the
Foxglove scene (:mod:`spacerobot_mj.runlog.scene`) and the Gymnasium environment's ``render()``. :class:`Camera`
renders a model camera for the video and the environment alike: the drawn groups only, shadows off after each
``update_scene`` and no offscreen multisampling, which bring 640x480 from ~35 ms to ~1.5 ms per frame (measured:
docs/benchmarks.md). It imports MuJoCo alone (no encoder, no MCAP); ``MUJOCO_GL`` is set by the package on import.
"""

from __future__ import annotations

import mujoco
import numpy as np
from mujoco.rendering.classic import gl_context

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
        # No multisampling in the offscreen buffer (read once, when the GL context is made); restored after.
        offsamples = model.vis.quality.offsamples
        model.vis.quality.offsamples = 0
        try:
            self._renderer = mujoco.Renderer(model, height=int(height), width=int(width))
        except ValueError:  # not wrapped below: a frame larger than offwidth x offheight, MuJoCo's message says so
            raise
        except Exception as err:
            backend = getattr(getattr(gl_context, "GLContext", None), "__module__", "none")
            raise RuntimeError(
                f"offscreen rendering failed with the GL backend {backend}; on a headless machine MUJOCO_GL=egl "
                "must be set before mujoco is first imported (importing spacerobot_mj sets it)"
            ) from err
        finally:
            model.vis.quality.offsamples = offsamples

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """The camera image of ``data`` (its forward pass current) as an ``(height, width, 3)`` uint8 array."""
        r = self._renderer
        r.update_scene(data, camera=self.camera_id, scene_option=self.option)
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        return r.render()

    def close(self) -> None:
        self._renderer.close()
