"""The run loop's sink: MCAP (/state, /tf, /scene, /log, /camera) and video.mp4 of a run.

It is fed by :func:`spacerobot_mj.runner.run` (``start``, ``block``, ``step``, ``close``): ``block``
gets rows of the recorded trajectory as they become final, ``step`` the live state for video frames;
it computes nothing about the run. Log times come from the integer control-step counter:
t_ns = T0 + k * dt_ns. ``/state`` has one message per control step; ``/tf`` one every 10 ms from t = 0,
the body poses of the recorded state of that step (``mj_kinematics`` of its qpos).
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np

from .mcap_log import DEFAULT_T0_NS, RunLogger
from .process import LoggerProcess, open_logger
from .scene import BodyFrames
from .video import VideoRecorder

__all__ = ["RunSink", "TF_RATE_HZ", "VIDEO_FPS"]

TF_RATE_HZ = 100  # /tf rate [Hz]; /scene is republished from it about once a second
VIDEO_FPS = 30
SCALARS = ("F_yd", "F_meas", "F_virtual", "F_friction_target", "F_contact", "plug_depth")


class RunSink:
    """Writes ``out/run.mcap`` (if ``mcap``) and ``out/video.mp4`` + /camera (if ``video``); the MCAP through a
    writer process unless ``writer_process`` is false (the same bytes either way)."""

    def __init__(
        self,
        out: Path,
        scenario,
        mcap: bool = True,
        video: bool = False,
        camera: str = "tracking",
        writer_process: bool = True,
    ):
        self.out, self.scenario, self.mcap, self.video, self.camera = Path(out), scenario, mcap, video, camera
        self.writer_process = writer_process  # MCAP written by a forked child (logging/process.py)
        self.log: RunLogger | LoggerProcess | None = None
        self.rec: VideoRecorder | None = None
        self.live = video  # the run loop calls step() only for video frames
        self._n_events = 0

    # -- loop hooks -----------------------------------------------------------------------------
    def start(self, sim) -> None:
        from ..artifacts import provenance
        from ..sim.model import build_spec

        sc = self.scenario
        self.dt_ns = round(sc.control_dt_s * 1e9)
        self.tf_every = max(1, round(1.0 / (TF_RATE_HZ * sc.control_dt_s)))
        text = Path(sc.source).read_text(encoding="utf-8") if Path(sc.source).exists() else ""
        if self.mcap:
            meta = {
                "scenario": sc.name,
                "scenario_config": sc.raw,
                "controller": sim.controller_name,
                "seed": sim.seed,
                "belief_params": sim.belief.as_dict(),
                "provenance": provenance(text),
            }
            xml = build_spec(sc.variant).to_xml().encode()
            self.log = (open_logger if self.writer_process else RunLogger)(
                self.out / "run.mcap",
                metadata=meta,
                attachments=[
                    ("model.xml", "application/xml", xml),
                    ("scenario.toml", "application/toml", text.encode()),
                ],
                model=sim.model,
            )
        if self.video:
            self.rec = VideoRecorder(sim.model, self.out / "video.mp4", fps=VIDEO_FPS, camera=self.camera)
            self._next_frame = 0
        st = sim.controller.state()
        self._has_V, self._has_W = "V" in st, "W_norm" in st
        self._scratch = mujoco.MjData(sim.model)  # kinematics of recorded states, for /tf
        self._frames = BodyFrames(sim.model)

    def _t_ns(self, k: int) -> int:
        return DEFAULT_T0_NS + k * self.dt_ns

    def block(self, sim, k0: int, k1: int) -> None:
        """Rows [k0, k1) of ``sim.traj`` are final: write /state, /tf (from the recorded qpos) and /log."""
        if self.log is None:
            return
        T = sim.traj.data
        rows = slice(k0, k1)
        X = T["X"][rows]
        stage = T["stage"][rows].astype(int)
        names = [s.name for s in sim.scenario.stages]
        columns = {key: T[key][rows] for key in ("t", "X_d", "X_c", "tau", "q", "qd", *SCALARS)}
        columns.update(
            stage=[names[i] for i in stage],
            stage_index=stage.tolist(),
            X=X,
            e=T["X_d"][rows] - X,
            e_c=T["X_c"][rows] - X,
            V=T["V"][rows] if self._has_V else np.zeros(k1 - k0),
            W_norm=T["W_norm"][rows] if self._has_W else np.zeros((k1 - k0, 4)),
        )
        self.log.write_states([self._t_ns(k) for k in range(k0, k1)], columns)
        for k in range(k0 + (-k0) % self.tf_every, k1, self.tf_every):
            self._scratch.qpos[:] = sim.qpos_log[k]
            mujoco.mj_kinematics(sim.model, self._scratch)
            self.log.write_tf_poses(self._t_ns(k), *self._frames.poses(self._scratch))
        self._flush_events(sim)
        self.log.flush()

    def step(self, sim, k: int) -> None:
        """Video frames from the live state: after step k the data holds the state at step k + 1."""
        if self.rec is None:
            return
        kd = min(k + 1, sim.n_steps - 1)
        t = kd * sim.scenario.control_dt_s
        while self._next_frame / VIDEO_FPS <= t + 1e-9 and self._next_frame / VIDEO_FPS <= sim.scenario.duration_s:
            packet = self.rec.frame(sim.data)
            if self.log is not None:
                self.log.write_video(DEFAULT_T0_NS + round(self._next_frame / VIDEO_FPS * 1e9), packet)
            self._next_frame += 1

    def _flush_events(self, sim) -> None:
        if self.log is None:
            return
        for t, level, text in sim.events[self._n_events :]:
            t_ns = DEFAULT_T0_NS + round(t / sim.scenario.control_dt_s) * self.dt_ns
            self.log.log(t_ns, level.lower(), text)  # events are appended in time order
        self._n_events = len(sim.events)

    def close(self, sim, status: str) -> None:
        try:
            if self.log is not None:
                self._flush_events(sim)
                self.log.attach("status.json", "application/json", json.dumps({"status": status}).encode())
        finally:
            try:
                if self.rec is not None:
                    self.rec.close()
            finally:
                if self.log is not None:
                    self.log.close()
