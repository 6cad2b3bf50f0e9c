"""The run loop's sink: MCAP (/state, /tf, /scene, /log, /camera) and video.mp4 of a run.

It is a sink of :func:`spacerobot_mj.run` (:class:`spacerobot_mj.core.sinks.Sink`: ``start``, ``block``, ``step``,
``close``): ``block`` gets rows of the recorded trajectory as they become final, ``step`` the live plant for
video frames; it computes nothing about the run. It hands each block's rows to the log as they are
(:func:`.blocks.block_rows`), which builds /state and /tf from them (:mod:`.blocks`), in the run's own process.
:func:`replay_to_sinks` feeds it a finished run instead. Log times come from the
integer control-step counter: t_ns = T0 + k * dt_ns. Each block's messages go out in log-time order
(RunLogger.flush), and ``/log`` events with the block they happened in.
"""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ..core.errors import OutputError
from .blocks import DEFAULT_T0_NS, TF_RATE_HZ, BlockLayout, block_rows

if TYPE_CHECKING:
    from .mcap_log import RunLogger
    from .video import VideoRecorder

__all__ = ["RunSink", "TF_RATE_HZ", "VIDEO_FPS", "replay_to_sinks"]

VIDEO_FPS = 30


class RunSink:
    """Writes ``out/run.mcap`` (if ``mcap``) and ``out/video.mp4`` + /camera (if ``video``)."""

    def __init__(self, out: Path, scenario, mcap: bool = True, video: bool = False, camera: str = "tracking"):
        self.out, self.scenario, self.mcap, self.video, self.camera = Path(out), scenario, mcap, video, camera
        self.log: RunLogger | None = None
        self.t0_ns = DEFAULT_T0_NS
        self.rec: VideoRecorder | None = None
        self.live = video  # step(): video frames from the live plant
        self._n_events = 0  # events of traj.events (appended as they happen) written to /log

    # -- loop hooks -----------------------------------------------------------------------------
    def start(self, info) -> None:
        from ..sim.mjcf import plant_mjspec

        sc = self.scenario
        self.layout = BlockLayout.of(sc, self.t0_ns)
        self.n_steps = info.n_steps
        model = info.model if info.model is not None else plant_mjspec(sc.plant).compile()
        text = sc.text()
        if self.mcap:
            meta = {
                "scenario": sc.name,
                "scenario_config": sc.raw,
                "controller": info.controller,
                "seed": info.seed,
                "belief_params": info.belief.as_dict(),
                "provenance": info.provenance,
            }
            xml = plant_mjspec(sc.plant).to_xml().encode()
            from .mcap_log import RunLogger

            with _writing(self.out / "run.mcap"):
                self.log = RunLogger(
                    self.out / "run.mcap",
                    metadata=meta,
                    attachments=[
                        ("model.xml", "application/xml", xml),
                        ("scenario.toml", "application/toml", text.encode()),
                    ],
                    model=model,
                    blocks=self.layout,
                )
        if self.video:
            from .video import VideoRecorder  # here: a run without video does not load PyAV and EGL

            with _writing(self.out / "video.mp4"):
                self.rec = VideoRecorder(model, self.out / "video.mp4", fps=VIDEO_FPS, camera=self.camera)
            self._next_frame = 0

    def block(self, traj, k0: int, k1: int) -> None:
        """Rows [k0, k1) of ``traj`` are final: to /state, /tf (built by the log, :mod:`.blocks`) and /log."""
        if self.log is None:
            return
        with _writing(self.out / "run.mcap"):
            self.log.write_block(k0, k1, block_rows(traj, k0, k1, self.layout))
            self._flush_events(traj, self.layout.t_ns(k1))
            self.log.flush()

    def step(self, plant, k: int) -> None:
        """Video frames from the live state: after step k the data holds the state at step k + 1."""
        if self.rec is None:
            return
        from .video import caption_at

        kd = min(k + 1, self.n_steps - 1)
        t = kd * self.scenario.control_dt_s
        while self._next_frame / VIDEO_FPS <= t + 1e-9 and self._next_frame / VIDEO_FPS <= self.scenario.duration_s:
            with _writing(self.out / "video.mp4"):
                packet = self.rec.frame(plant.data, caption_at(self.scenario, self._next_frame / VIDEO_FPS))
            if self.log is not None:
                with _writing(self.out / "run.mcap"):
                    self.log.write_video(self.t0_ns + round(self._next_frame / VIDEO_FPS * 1e9), packet)
            self._next_frame += 1

    def _flush_events(self, traj, until_ns: int | None = None) -> None:
        """/log: the events not yet written, up to ``until_ns`` (exclusive; all if None), in time order."""
        if self.log is None:
            return
        events = traj.events
        while self._n_events < len(events):
            t, level, text = events[self._n_events]
            t_ns = self.layout.t_ns(round(t / self.scenario.control_dt_s))
            if until_ns is not None and t_ns >= until_ns:
                break
            self.log.log(t_ns, level.lower(), text)  # events are appended in time order
            self._n_events += 1

    def close(self, traj, status: str) -> None:
        """Finish the files (the MCAP's summary, the video's trailer); every file is closed even if one fails."""
        mcap = self.out / "run.mcap"
        try:
            if self.log is not None:
                with _writing(mcap):
                    self._flush_events(traj)
                    self.log.attach("status.json", "application/json", json.dumps({"status": status}).encode())
        finally:
            try:
                if self.rec is not None:
                    with _writing(self.out / "video.mp4"):
                        self.rec.close()
            finally:
                if self.log is not None:
                    with _writing(mcap):
                        self.log.close()


@contextmanager
def _writing(path: Path):
    """An OSError while writing ``path`` is an :class:`~spacerobot_mj.core.errors.OutputError` naming it."""
    try:
        yield
    except OSError as exc:
        raise OutputError(path, OutputError.of(exc).reason) from None


class _Replayed:
    """A finished run's recorded state at one step, as a live sink sees a plant (``.data`` after mj_forward)."""

    def __init__(self, model):
        self.model, self.data = model, mujoco.MjData(model)

    def at(self, qpos: np.ndarray) -> _Replayed:
        self.data.qpos[:] = qpos
        mujoco.mj_forward(self.model, self.data)  # cameras (trackcom) need more than mj_kinematics
        return self


def replay_to_sinks(result, out: Path, mcap: bool = True, video: bool = False, camera: str = "tracking") -> None:
    """Write run.mcap (and video.mp4) of a finished run from its trajectory, through :class:`RunSink`."""
    from ..core.recording import BLOCK_STEPS
    from ..core.sinks import RunInfo
    from ..sim.mjcf import plant_mjspec

    sc, traj = result.scenario, result.trajectory
    model = plant_mjspec(sc.plant).compile()
    info = RunInfo(sc, result.controller, result.seed, result.belief, result.truth, model,
                   traj.meta.get("provenance", {}), traj.length)  # fmt: skip
    sink = RunSink(out, sc, mcap=mcap, video=video, camera=camera)
    status = traj.meta.get("status", "ok")
    sink.start(info)
    try:
        if video and traj.qpos is not None:
            state, dt = _Replayed(model), sc.control_dt_s
            for k in range(traj.length - 1):  # as in the run: after step k the state is that of step k + 1
                if sink._next_frame / VIDEO_FPS <= (k + 1) * dt + 1e-9:
                    sink.step(state.at(traj.qpos[k + 1]), k)
        for k0 in range(0, traj.length, BLOCK_STEPS):  # the blocks of the run
            sink.block(traj, k0, min(k0 + BLOCK_STEPS, traj.length))
    finally:
        sink.close(traj, status)
