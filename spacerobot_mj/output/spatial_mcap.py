"""A spatial run as an MCAP file: ``/tf`` and ``/scene`` in 3-D, ``/log`` (the planar run's channels, written after
the run from its recorded ``qpos``; docs/spatial_model.md).

The planar :class:`~spacerobot_mj.output.mcap_log.RunLogger` is model-agnostic: given the spatial MjModel, its ``/tf``
follows the MJCF's body tree (each body's pose in its parent's frame: world -> carrier on its free joint -> the six
links -> the plug, carrier -> hole -> the pads) and its ``/scene`` the MJCF's geoms, frame-locked to them; the layout's
3D panel shows the robot. The poses are replayed from trajectory.npz's ``qpos`` rows with ``mj_kinematics`` every
``tf_period_s`` (data flows one way: the run records, this sink only writes). No ``/state`` yet (its fields are the
planar robot's).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import mujoco

from ..sim.spatial_model import load_spatial_model
from .blocks import DEFAULT_T0_NS
from .mcap_log import RunLogger

__all__ = ["TF_PERIOD_S", "write_spatial_mcap"]

TF_PERIOD_S = 0.01  # [s] /tf every 10 ms (100 Hz: what viewers draw without warnings)
_NS = 1_000_000_000


def write_spatial_mcap(result: Any, path: Path, tf_period_s: float = TF_PERIOD_S) -> Path:
    """Write ``result`` (a :class:`~spacerobot_mj.core.spatial_run.SpatialRunResult`) to ``path``."""
    sc = result.scenario
    model, _ = load_spatial_model(sc.variant)
    data = mujoco.MjData(model)
    qpos, t = result.arrays["qpos"], result.arrays["t"]
    every = max(1, round(tf_period_s / sc.control_dt_s))
    meta = {"scenario": sc.name, "model": sc.model, "controller": result.controller, "seed": result.seed,
            "status": result.status}  # fmt: skip
    with RunLogger(path, metadata=meta, model=model) as log:
        events = sorted(result.events, key=lambda e: e[0])
        ev = 0
        for k in range(0, len(t), every):
            t_ns = DEFAULT_T0_NS + round(float(t[k]) * _NS)
            while ev < len(events) and events[ev][0] <= t[k] + 1e-12:
                te, level, text = events[ev]
                log.log(DEFAULT_T0_NS + round(te * _NS), level, text)
                ev += 1
            data.qpos[:] = qpos[k]
            mujoco.mj_kinematics(model, data)
            log.write_tf(t_ns, data)
        for te, level, text in events[ev:]:
            log.log(DEFAULT_T0_NS + round(max(te, float(t[-1]) if len(t) else 0.0) * _NS), level, text)
        log.flush()
    return Path(path)
