"""Offscreen video of a run: MuJoCo renders a camera, libx264 encodes it to an MP4 and to per-frame Annex B.

Each :meth:`VideoRecorder.frame` renders the current ``MjData``, encodes one H.264 frame and returns its
NAL units in Annex B form, ready for a ``foxglove.CompressedVideo`` message (``/camera``); the same packet
goes into the MP4 file. Encoder settings follow what Foxglove decodes: no B-frames (``tune=zerolatency``,
which also removes the lookahead so every frame comes out at once), SPS/PPS repeated on every keyframe,
one keyframe per second of video (seekable), ``yuv420p``.

The frames are those of :class:`spacerobot_mj.output.camera.Camera` (the drawn groups, rendering on the CPU).
"""

from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path

import av
import mujoco

from .camera import Camera

__all__ = [
    "VideoRecorder", "annexb_nal_types", "burn_in", "caption_at", "render_qpos", "render_saved_run", "scenario_model",
]  # fmt: skip


class VideoRecorder:
    """Renders a model camera and encodes it as H.264 to an MP4 file and per-frame Annex B bytes.

    Args:
        model: the compiled model; its ``<visual><global offwidth offheight/>`` must cover the frame size.
        path_mp4: the MP4 file to write.
        width: frame width [px].
        height: frame height [px].
        fps: video frame rate [1/s]; the caller renders every ``1 / (fps * dt)`` physics steps.
        camera: name of an MJCF camera.
        crf: x264 constant rate factor (lower is better quality, larger files) [-].
        preset: x264 speed preset.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        path_mp4: str | os.PathLike[str],
        width: int = 640,
        height: int = 480,
        fps: int = 30,
        camera: str = "tracking",
        crf: int = 23,
        preset: str = "veryfast",
    ) -> None:
        self.width, self.height, self.fps = int(width), int(height), int(fps)
        self.path = Path(path_mp4)
        if self.width % 2 or self.height % 2:
            raise ValueError(f"yuv420p needs an even frame size, got {self.width}x{self.height}")
        self._camera = Camera(model, self.width, self.height, camera)
        self._container = None
        try:
            self._container = av.open(str(self.path), mode="w", format="mp4")
            stream = self._container.add_stream("libx264", rate=self.fps)
            stream.width, stream.height, stream.pix_fmt = self.width, self.height, "yuv420p"
            stream.time_base = Fraction(1, self.fps)
            stream.options = {
                "preset": preset,
                "tune": "zerolatency",  # bframes=0, no lookahead: one packet out per frame in
                "crf": str(crf),
                "x264-params": f"keyint={self.fps}:min-keyint={self.fps}:scenecut=0:bframes=0:repeat-headers=1",
            }
            self._stream = stream
        except BaseException:
            self.close()
            raise
        self._n = 0
        self._closed = False

    @property
    def frame_count(self) -> int:
        """Frames encoded so far."""
        return self._n

    def render(self, data: mujoco.MjData):
        """The camera image of ``data`` as an ``(height, width, 3)`` uint8 RGB array."""
        return self._camera.render(data)

    def frame(self, data: mujoco.MjData, caption: str = "") -> bytes:
        """Render, encode and mux one frame; return its H.264 Annex B bytes (SPS/PPS included on keyframes).
        ``caption`` (e.g. the time and the stage) is burned into the top left corner."""
        if self._closed:
            raise ValueError("frame() after the recorder was closed")
        image = self.render(data)
        if caption:
            image = burn_in(image, caption)
        vf = av.VideoFrame.from_ndarray(image, format="rgb24")
        vf.pts = self._n
        self._n += 1
        out = []
        container = self._container
        if container is None:
            raise ValueError("frame after the video recorder was closed")
        for packet in self._stream.encode(vf):
            out.append(bytes(packet))
            container.mux(packet)
        return b"".join(out)

    def close(self) -> None:
        """Flush the encoder, finish the MP4 and free the renderer. Idempotent."""
        if getattr(self, "_closed", False):
            return
        self._closed = True
        try:
            if self._container is not None:
                try:
                    if hasattr(self, "_stream"):
                        for packet in self._stream.encode(None):
                            self._container.mux(packet)
                finally:
                    self._container.close()
        finally:
            self._camera.close()

    def __enter__(self) -> VideoRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


CAPTION_PX = 18  # caption font size [px]


def burn_in(image, text: str):
    """``image`` (H, W, 3 uint8) with ``text`` in white on a dark band at the top left."""
    import numpy as np
    from PIL import Image, ImageDraw

    img = Image.fromarray(np.ascontiguousarray(image))
    draw = ImageDraw.Draw(img)
    font = _font()
    left, top, right, bottom = draw.textbbox((8, 6), text, font=font)
    draw.rectangle((left - 6, top - 4, right + 6, bottom + 4), fill=(20, 20, 24))
    draw.text((8, 6), text, fill=(255, 255, 255), font=font)
    return np.asarray(img)


def _font():
    from PIL import ImageFont

    global _FONT
    if _FONT is None:
        try:
            _FONT = ImageFont.load_default(size=CAPTION_PX)  # FreeType builds of Pillow: a scalable font
        except (TypeError, OSError):
            _FONT = ImageFont.load_default()
    return _FONT


_FONT = None


def caption_at(scenario, t: float) -> str:
    """The burned-in caption at time ``t`` [s]: the time and the stage's name."""
    name = next((s.name for s in reversed(scenario.stages) if s.t_start <= t + 1e-9), scenario.stages[0].name)
    return f"t = {t:6.2f} s   {name}"


def annexb_nal_types(data: bytes) -> list[int]:
    """NAL unit types in an Annex B byte string (7 SPS, 8 PPS, 5 IDR slice, 1 non-IDR slice)."""
    types: list[int] = []
    i, n = 0, len(data)
    while True:
        i = data.find(b"\x00\x00\x01", i)
        if i < 0 or i + 3 >= n:
            return types
        types.append(data[i + 3] & 0x1F)
        i += 3


def render_saved_run(
    run_dir: Path | str, fps: int = 30, width: int = 640, height: int = 480, camera: str = "tracking"
) -> Path:
    """Render ``run_dir/video.mp4`` again from ``trajectory.npz`` and ``scenario.toml`` of a run (planar or
    spatial: the scenario's ``model`` picks the MJCF)."""
    import numpy as np

    from ..core.scenario import load_scenario

    run_dir = Path(run_dir)
    for f in ("trajectory.npz", "scenario.toml"):
        if not (run_dir / f).exists():
            raise FileNotFoundError(f"{run_dir}: no {f}; is this a run directory written by 'spacerobot-mj run'?")
    scenario = load_scenario(run_dir / "scenario.toml")
    traj = np.load(run_dir / "trajectory.npz")
    return render_qpos(scenario, traj["qpos"], traj["t"], run_dir / "video.mp4", fps, width, height, camera)


def scenario_model(scenario) -> mujoco.MjModel:
    """The ground-truth MjModel a scenario runs on: the planar plant's, or the spatial robot's variant."""
    if getattr(scenario, "spatial", False):
        from ..sim.spatial_model import load_spatial_model

        return load_spatial_model(scenario.variant)[0]
    from ..sim.mjcf import load_plant_model

    return load_plant_model(scenario.plant)[0]


def render_qpos(scenario, qpos, t, path: Path, fps: int = 30, width: int = 640, height: int = 480,
                camera: str = "tracking") -> Path:  # fmt: skip
    """``path`` (an MP4) from the recorded ``qpos`` rows at times ``t`` [s] of a run of ``scenario``: one frame
    every ``1 / fps`` s of the run, each from the row nearest in time (``mj_forward``: the tracking camera follows
    the centre of mass), captioned with the time and the stage."""
    import numpy as np

    model = scenario_model(scenario)
    data = mujoco.MjData(model)
    with VideoRecorder(model, path, width=width, height=height, fps=fps, camera=camera) as rec:
        n = int(np.floor(t[-1] * fps + 1e-9)) + 1 if len(t) else 0
        for j in range(n):
            k = min(int(round(j / fps / scenario.control_dt_s)), len(t) - 1)
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)  # cameras (trackcom) need more than mj_kinematics
            rec.frame(data, caption_at(scenario, j / fps))
    return Path(path)
