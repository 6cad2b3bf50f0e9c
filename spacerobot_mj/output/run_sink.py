"""The run loop's sink: MCAP (/state, /tf, /scene, /log, /camera) and video.mp4 of a run, and its live view.

It is a sink of :func:`spacerobot_mj.run` (:class:`spacerobot_mj.core.sinks.Sink`: ``start``, ``block``, ``step``,
``close``): ``block`` gets rows of the recorded trajectory as they become final, ``step`` the live plant for
video frames; it computes nothing about the run. It hands each block's rows to the log as they are
(:func:`.blocks.block_rows`), which builds /state and /tf from them (:mod:`.blocks`), in the run's own process.
:func:`replay_to_sinks` feeds it a finished run instead. Log times come from the
integer control-step counter: t_ns = T0 + k * dt_ns. Each block's messages go out in log-time order
(RunLogger.flush), and ``/log`` events with the block they happened in.

Live (``live=``, a :class:`~.live.LiveView`): the log feeds the view too. A block's rows are final only when the
block ends, so a live sink seals each block and releases its messages one block later, as the run's steps pass
their log times (``step``): a viewer sees the run smoothly, :data:`LIVE_LAG_STEPS` behind the simulation. At the
end the last block is released on the pacer's clock (if the run is paced: its lead, the first block run unpaced,
makes up for it) or at once; the file gets the same messages in the same order and chunks as without a live view.
"""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from ..core.errors import OutputError
from ..core.recording import BLOCK_STEPS
from .blocks import DEFAULT_T0_NS, TF_RATE_HZ, BlockLayout, block_rows

if TYPE_CHECKING:
    from .live import LiveView
    from .mcap_log import RunLogger
    from .pacing import Pacer
    from .video import VideoRecorder

__all__ = ["LIVE_LAG_STEPS", "RunSink", "TF_RATE_HZ", "VIDEO_FPS", "replay_to_sinks"]

VIDEO_FPS = 30
LIVE_LAG_STEPS = BLOCK_STEPS  # a live view shows step k when the run is at step k + this (a block: rows are final)
RELEASE_PERIOD_S = 0.01  # a live view gets the messages due every this much simulated time [s] (/state_100hz's)
#: statuses whose last block a paced live view plays out at the pace (the others: at once)
_PLAYED_OUT = ("ok", "force_limit", "diverged", "controller_error")


class RunSink:
    """Writes ``out/run.mcap`` (if ``mcap``) and ``out/video.mp4`` + /camera (if ``video``), and feeds ``view`` (a
    :class:`~.live.LiveView`, then ``out`` may be None: no files); ``pacer``: the run's :class:`~.pacing.Pacer`,
    whose clock plays out the last block; ``wait``: wait for the view's first client before the first step."""

    def __init__(self, out: Path | None, scenario, mcap: bool = True, video: bool = False, camera: str = "tracking",
                 view: LiveView | None = None, pacer: Pacer | None = None, wait: bool = False):  # fmt: skip
        if out is None and (mcap or video):
            raise ValueError("RunSink: files (mcap, video) need an output folder")
        self.out = Path(out) if out is not None else None
        self._mcap = Path(self.out or ".") / "run.mcap"  # the file (named in an OutputError)
        self.scenario, self.mcap, self.video, self.camera = scenario, mcap, video, camera
        self.view, self.pacer, self.wait = view, pacer, wait
        self.log: RunLogger | None = None
        self.t0_ns = DEFAULT_T0_NS
        self.rec: VideoRecorder | None = None
        self.live = video or view is not None  # step(): video frames from the live plant, the view's release
        self._n_events = 0  # events of traj.events (appended as they happen) written to /log
        self._release_k = 1 << 62  # the next step at which step() releases the live view's messages (none: never)

    # -- loop hooks -----------------------------------------------------------------------------
    def start(self, info) -> None:
        from ..sim.mjcf import plant_mjspec

        sc = self.scenario
        self.layout = BlockLayout.of(sc, self.t0_ns)
        self.n_steps = info.n_steps
        if self.view is not None:
            self._release_every = max(1, round(RELEASE_PERIOD_S / sc.control_dt_s))
            self._release_k = LIVE_LAG_STEPS - 1
        model = info.model if info.model is not None else plant_mjspec(sc.plant).compile()
        if self.mcap or self.view is not None:
            from .mcap_log import RunLogger

            meta: dict = {}
            files: list[tuple[str, str, bytes]] = []
            if self.mcap:  # what only a file keeps
                meta = {
                    "scenario": sc.name,
                    "scenario_config": sc.raw,
                    "controller": info.controller,
                    "seed": info.seed,
                    "belief_params": info.belief.as_dict(),
                    "provenance": info.provenance,
                }
                xml = plant_mjspec(sc.plant).to_xml().encode()
                toml = sc.text().encode()
                files = [("model.xml", "application/xml", xml), ("scenario.toml", "application/toml", toml)]
            with _writing(self._mcap):
                self.log = RunLogger(self._mcap if self.mcap else None, metadata=meta, attachments=files, model=model,
                                     blocks=self.layout, live=self.view)  # fmt: skip
        try:
            if self.video:
                from .video import VideoRecorder  # here: a run without video does not load PyAV and EGL

                assert self.out is not None
                with _writing(self.out / "video.mp4"):
                    self.rec = VideoRecorder(model, self.out / "video.mp4", fps=VIDEO_FPS, camera=self.camera)
                self._next_frame = 0
            if self.wait and self.view is not None:
                self.view.wait_for_client()
        except BaseException:  # the loop closes only the sinks that started: close what this one opened
            self._close_files()
            raise

    def block(self, traj, k0: int, k1: int) -> None:
        """Rows [k0, k1) of ``traj`` are final: to /state, /tf (built by the log, :mod:`.blocks`) and /log."""
        if self.log is None:
            return
        with _writing(self._mcap):
            self.log.write_block(k0, k1, block_rows(traj, k0, k1, self.layout))
            self._flush_events(traj, self.layout.t_ns(k1))
            if self.view is None:
                self.log.flush()
            else:
                self.log.seal()  # released by step() as the run passes its log times

    def step(self, plant, k: int) -> None:
        """Video frames from the live state (after step k the data holds the state at step k + 1); the live
        view's messages one block behind."""
        if self.rec is not None:
            self._video_frames(plant, k)
        if k >= self._release_k and self.log is not None:  # every 10 ms of the view's clock (not every step)
            self._release_k = k + self._release_every
            with _writing(self._mcap):
                self.log.release(self.layout.t_ns(k + 1 - LIVE_LAG_STEPS))

    def _video_frames(self, plant, k: int) -> None:
        from .video import caption_at

        assert self.rec is not None and self.out is not None
        kd = min(k + 1, self.n_steps - 1)
        t = kd * self.scenario.control_dt_s
        while self._next_frame / VIDEO_FPS <= t + 1e-9 and self._next_frame / VIDEO_FPS <= self.scenario.duration_s:
            with _writing(self.out / "video.mp4"):
                packet = self.rec.frame(plant.data, caption_at(self.scenario, self._next_frame / VIDEO_FPS))
            if self.log is not None:
                with _writing(self._mcap):
                    self.log.write_video(self.t0_ns + round(self._next_frame / VIDEO_FPS * 1e9), packet)
            self._next_frame += 1

    def _play_out(self, traj) -> None:
        """The live view's last block: released on the pacer's clock, as step() would have (one block late)."""
        if self.log is None or self.pacer is None:
            return
        dt, lay = self.scenario.control_dt_s, self.layout
        last = traj.length - 1  # the last step's state
        for k in [*range(last, last + LIVE_LAG_STEPS, lay.tf_every), last + LIVE_LAG_STEPS]:
            self.pacer.wait((k + 1) * dt)
            self.log.release(lay.t_ns(k + 1 - LIVE_LAG_STEPS))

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
        """Finish the files (the MCAP's summary, the video's trailer); every file is closed even if one fails.
        A live view gets the rest of the run first (see the module docstring); the view itself is its owner's."""
        try:
            if self.log is not None:
                with _writing(self._mcap):
                    self._flush_events(traj)
                    if self.view is not None:
                        if status in _PLAYED_OUT:
                            self._play_out(traj)
                        self.log.release()
                    self.log.attach("status.json", "application/json", json.dumps({"status": status}).encode())
        finally:
            self._close_files()

    def _close_files(self) -> None:
        try:
            if self.rec is not None and self.out is not None:
                with _writing(self.out / "video.mp4"):
                    self.rec.close()
        finally:
            if self.log is not None:
                with _writing(self._mcap):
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
