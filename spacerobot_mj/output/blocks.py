"""Blocks of the recorded trajectory as log messages: ``/state``, its companions ``/state_100hz`` and
``/state_50hz``, and ``/tf``.

The run sink (:mod:`.sink`) hands the log the rows of each block as they become final, as they are recorded
(:func:`block_rows`: views of the trajectory's channels, nothing computed); the log turns them into messages
(:class:`BlockWriter`, called by :meth:`.mcap_log.RunLogger.write_block`): the ``/state`` columns (the errors,
the stage names, the controller-reported channels, zeros where a controller did not report them) and the
``/tf`` body poses (``mj_kinematics`` of the recorded qpos).

Log times come from the integer control-step counter: t_ns = t0_ns + k * dt_ns, with t0_ns = 0 by default: the log
time is the simulation time, so a viewer's timeline reads simulation seconds. ``/state`` has one message per control
step, ``/state_100hz`` the same every 10 ms and ``/state_50hz`` every 20 ms (the viewer's plots: Foxglove-compatible
viewers warn about topics above 60 Hz); ``/tf`` one every 20 ms (50 Hz) from step 0. This module imports neither
mcap nor protobuf.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from ..sim.hole import CONTACT_STATES

__all__ = ["COMPANION_PERIODS_S", "BlockLayout", "BlockWriter", "block_rows", "DEFAULT_T0_NS", "TF_RATE_HZ"]

#: log time of step 0 [ns]: 0, so that log time = simulation time (a fixed value makes files reproducible)
DEFAULT_T0_NS = 0
TF_RATE_HZ = 50  # /tf rate [Hz], under the viewers' 60 Hz; /scene is republished from it about once a second
#: the companions of /state (the same messages, fewer) -> their period [s]: /state_50hz is what the layout plots
COMPANION_PERIODS_S = {"state_100hz": 0.01, "state_50hz": 0.02}
#: /state fields that are trajectory channels of the same name
SAME = ("t", "X", "X_d", "X_c", "tau", "F_yd", "F_meas", "F_virtual", "F_friction_target", "F_contact", "plug_depth",
        "F_meas_sensed", "contact_norm", "plug_lateral", "plug_tilt", "F_lock", "F_resist")  # fmt: skip
#: /state field -> trajectory channel, where the names differ
RENAMED = {
    "q": "true.q_theta",
    "qd": "true.q_theta_dot",
    "q_sensed": "sensed.q_theta",
    "qd_sensed": "sensed.q_theta_dot",
    "wrist_force": "true.wrist_force",
    "wrist_force_sensed": "sensed.wrist_force",
    "tau_cmd": "tau_cmd",
    "wrist_torque": "true.wrist_torque",
}
#: channels a block carries when the run has them: the clearance hole's contact state, and what the controller
#: reported in ``state()`` under the documented names (docs/controllers.md) -> the /state field's shape per row
OPTIONAL = {"contact_state": (), "controller.X_c": (4,), "controller.V": (), "controller.W_norm": (4,)}
QPOS_TF = "qpos@tf"  # the rows' key of the recorded qpos at the /tf steps of the block
#: /state ``contact`` by ``contact_state``: the clearance hole's names, "n/a" for -1 (the pad hole has no such state)
CONTACT_NAMES = {-1: "n/a", **dict(enumerate(CONTACT_STATES))}


@dataclass(frozen=True)
class BlockLayout:
    """What turns a block's step numbers into log times and its rows into messages; fixed for a run."""

    t0_ns: int  # log time of step 0 [ns]
    dt_ns: int  # control period [ns]
    tf_every: int  # /tf every this many steps, from step 0
    companions: tuple[tuple[str, int], ...]  # (/state companion key, every this many steps, from step 0)
    stage_names: tuple[str, ...]  # /state ``stage`` by stage index
    force_limit_n: float = 0.0  # /state ``force_limit``: the scenario's limit on the net contact force [N]

    @classmethod
    def of(cls, scenario: Any, t0_ns: int = DEFAULT_T0_NS) -> BlockLayout:
        dt = scenario.control_dt_s
        return cls(
            t0_ns=int(t0_ns),
            dt_ns=round(dt * 1e9),
            tf_every=max(1, round(1.0 / (TF_RATE_HZ * dt))),
            companions=tuple((key, max(1, round(period / dt))) for key, period in COMPANION_PERIODS_S.items()),
            stage_names=tuple(s.name for s in scenario.stages),
            force_limit_n=float(scenario.force_limit_n),
        )

    def t_ns(self, k: int) -> int:
        return self.t0_ns + k * self.dt_ns

    def first(self, k0: int, every: int) -> int:
        """The first step ≥ k0 that is a multiple of ``every``."""
        return k0 + (-k0) % every


def block_rows(traj: Any, k0: int, k1: int, layout: BlockLayout) -> dict[str, np.ndarray]:
    """Rows [k0, k1) of the channels a block's messages are made of (views of ``traj``'s buffers)."""
    rows = slice(k0, k1)
    out = {key: traj.buffer(key)[rows] for key in (*SAME, "stage", "in_hole", *RENAMED.values())}
    out.update({key: traj.buffer(key)[rows] for key in OPTIONAL if key in traj})
    out[QPOS_TF] = traj.qpos[layout.first(k0, layout.tf_every) : k1 : layout.tf_every]
    return out


class BlockWriter:
    """Writes a block's messages to a log (a :class:`~.mcap_log.RunLogger` with the run's model, for /tf)."""

    def __init__(self, layout: BlockLayout, model: mujoco.MjModel) -> None:
        self.layout = layout
        self._model = model
        self._scratch = mujoco.MjData(model)  # kinematics of recorded states, for /tf

    def write(self, log: Any, k0: int, k1: int, rows: Mapping[str, np.ndarray]) -> None:
        lay = self.layout
        columns = state_columns(rows, k1 - k0, lay.stage_names, lay.force_limit_n)
        log.write_states([lay.t_ns(k) for k in range(k0, k1)], columns)
        for key, every in lay.companions:
            keep = np.arange(lay.first(k0, every), k1, every) - k0
            if keep.size:
                picked = keep.tolist()
                log.write_states(
                    [lay.t_ns(k0 + i) for i in picked],
                    {name: [v[i] for i in picked] if isinstance(v, list) else v[keep] for name, v in columns.items()},
                    key=key,
                )
        data = self._scratch
        for k, qpos in zip(range(lay.first(k0, lay.tf_every), k1, lay.tf_every), rows[QPOS_TF], strict=True):
            data.qpos[:] = qpos
            mujoco.mj_kinematics(self._model, data)
            log.write_tf(lay.t_ns(k), data)


def state_columns(rows: Mapping[str, np.ndarray], n: int, stage_names: tuple[str, ...], force_limit_n: float = 0.0
                  ) -> dict[str, Any]:  # fmt: skip
    """The ``/state`` fields (:data:`.state.STATE_FIELDS`) as columns of ``n`` values, from a block's rows."""
    columns: dict[str, Any] = {key: np.asarray(rows[key]) for key in SAME}
    columns.update({field: np.asarray(rows[channel]) for field, channel in RENAMED.items()})
    X = columns["X"]
    stage = np.asarray(rows["stage"]).astype(int)
    cs = rows.get("contact_state")
    X_c = columns["X_c"]  # the testbed's compliant reference, what the spec is judged on (core/compliance.py)
    contact = np.asarray(cs).astype(int).tolist() if cs is not None else [-1] * n
    columns.update(
        contact_state=contact,
        contact=[CONTACT_NAMES[c] for c in contact],
        force_limit=np.full(n, force_limit_n),
        stage=[stage_names[i] for i in stage],
        stage_index=stage.tolist(),
        X_c_reported=_reported(rows, "X_c", n),
        in_hole=np.asarray(rows["in_hole"]).astype(int).tolist(),
        e=columns["X_d"] - X,
        e_c=X_c - X,
        V=_reported(rows, "V", n),
        W_norm=_reported(rows, "W_norm", n),
        e_F=columns["F_yd"] - columns["F_meas"],
    )
    return columns


def _reported(rows: Mapping[str, np.ndarray], key: str, n: int) -> np.ndarray:
    """A controller-reported channel's rows, zeros where the controller did not report it (or not in its shape)."""
    name = "controller." + key
    shape = (n, *OPTIONAL[name])
    v = rows.get(name)
    if v is not None and np.shape(v) == shape:
        return np.nan_to_num(np.asarray(v, dtype=float), nan=0.0)
    return np.zeros(shape)
