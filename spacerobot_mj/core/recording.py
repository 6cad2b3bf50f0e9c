"""Recording a run into its :class:`~.trajectory.Trajectory`: per step what must be copied in time, per block the
channels derived from it.

Per step: the ground truth's raw state (:class:`~spacerobot_mj.sim.recorder.TruthRecorder`), what the controller
was given (when a sensor model is on), the commanded and the applied torque, the fixture's state and the
controller's ``state()`` (:class:`~.state_log.StateLog`). Per block (:meth:`Recording.flush`): the truth channels
(the recorder derives them into the trajectory's buffers), the reference rows, the torque the actuators applied,
and the virtual force of Liu & Chen 2023, eq. 6 from the gains the controller reported.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..sim.recorder import FIXTURE_CHANNELS, TRUTH_CHANNELS, TruthRecorder
from .compliance import CompliantReference
from .state_log import ControllerStateError, StateLog
from .trajectory import CONTROLLER_PREFIX, Trajectory

__all__ = ["BLOCK_STEPS", "ControllerStateError", "Recording"]

BLOCK_STEPS = 250  # rows derived and handed to the sinks at a time (0.25 s at 1 kHz), and the raw ring size
_SENSED = ("q_theta", "q_theta_dot", "wrist_force", "wrist_torque")
_GAINS = ("M_Bt", "B_Bt", "K_Bt")  # the impedance gains a controller may report (docs/controllers.md)


class Recording:
    """The rows of one run (see the module docstring): :meth:`snapshot`, :meth:`record_sensed`, :meth:`record` each
    step, :meth:`flush` per block."""

    def __init__(self, plant: Any, traj: Trajectory, ref_table: Any, scenario: Any, belief: Any):
        self.plant, self.traj, self.ref = plant, traj, ref_table
        traj.qpos = np.full((traj.capacity, plant.model.nq), np.nan)
        stages = scenario.stages
        tip = np.array([s.tracked == "plug_tip" for s in stages])
        axes = np.array([s.axis for s in stages], dtype=float)
        out = {n: traj.buffer(n) for n in (*TRUTH_CHANNELS, *FIXTURE_CHANNELS)}
        self.truth = TruthRecorder(plant, tip, axes, out, traj.qpos, BLOCK_STEPS)
        if self.truth.has_contact_state:  # the clearance hole (docs/jamming.md)
            out["contact_state"] = traj.add_channel("contact_state", (), "-")
        self._axes = axes
        self._tau_cmd, self._tau = traj.buffer("tau_cmd"), traj.buffer("tau")
        self._sensed = {n: traj.buffer("sensed." + n) for n in _SENSED}
        self.sensed_given = False  # sensed.* recorded per step (a sensor model), else equal to the true values
        self._state = StateLog(traj, BLOCK_STEPS)  # the controller.<key> channels
        self.compliance = CompliantReference(traj, scenario, belief, scenario.control_dt_s)
        self.rows = 0  # raw rows recorded
        self.flushed = 0  # rows whose channels are derived

    # -- per step ------------------------------------------------------------------------------
    def snapshot(self, k: int) -> None:
        """Step ``k``'s raw ground truth, before anything of this step touches the plant's data."""
        if k - self.flushed >= BLOCK_STEPS:
            self.flush()
        self.truth.snapshot(k)

    def record_sensed(self, k: int, obs: Any) -> None:
        """What the controller was given at step ``k`` (called only when a sensor model is on)."""
        s = self._sensed
        s["q_theta"][k] = obs.q_theta
        s["q_theta_dot"][k] = obs.q_theta_dot
        s["wrist_force"][k] = obs.wrist_force
        s["wrist_torque"][k] = obs.wrist_torque
        self.sensed_given = True

    def record(self, k: int, tau_cmd: np.ndarray, tau_applied: np.ndarray, state: Any) -> None:
        """Step ``k``'s torque command, the torque sent to the actuators, the fixture's state (after the plant's
        ``actuate``) and the controller's state."""
        self._tau_cmd[k] = tau_cmd
        self._tau[k] = tau_applied
        self.truth.fixture(k)
        self._state.record(k, state)
        self.rows = k + 1

    # -- per block -----------------------------------------------------------------------------
    def flush(self) -> tuple[int, int]:
        """Derive the channels of the rows not yet derived; returns that row range."""
        k0, k1 = self.flushed, self.rows
        if k1 <= k0:
            return k0, k0
        self._state.flush(k1)  # the controller's channels first: F_virtual below reads its gains
        T, R, rows = self.traj, self.ref, slice(k0, k1)
        stage = R.stage[rows]
        sensed_wf = self._sensed["wrist_force"][rows] if self.sensed_given else None
        self.truth.derive(k0, k1, stage, sensed_wf)
        for key in ("t", "stage", "X_d", "X_d_dot", "X_d_ddot", "F_yd"):
            T.buffer(key)[rows] = getattr(R, key)[rows]
        self._tau[rows] = np.clip(self._tau[rows], self.plant.ctrl_lo, self.plant.ctrl_hi)
        if not self.sensed_given:
            for n in _SENSED:
                self._sensed[n][rows] = T.buffer("true." + n)[rows]
        self._virtual_force(rows, self._axes[stage])
        self.compliance.flush(k0, k1)  # the testbed's X_c (core/compliance.py)
        T.length = k1
        self.flushed = k1
        return k0, k1

    def _virtual_force(self, rows: slice, axes: np.ndarray) -> None:
        """F_virtual of the rows, if the controller reports its impedance gains."""
        T = self.traj
        if any(T.controller(g) is None for g in _GAINS):
            return
        M, B, K = (T.buffer(CONTROLLER_PREFIX + g)[rows] for g in _GAINS)
        X, X_dot, X_ddot = (T.buffer(k)[rows] for k in ("X", "X_dot", "X_ddot"))
        X_d, X_d_dot, X_d_ddot = (T.buffer(k)[rows] for k in ("X_d", "X_d_dot", "X_d_ddot"))
        # Liu & Chen 2023, eq. 6, along n: F_Bt = M_Bt (X_ddot - X_d_ddot) + B_Bt (X_dot - X_d_dot) + K_Bt (X - X_d)
        F = M[:, None] * (X_ddot - X_d_ddot) + B[:, None] * (X_dot - X_d_dot)
        T.buffer("F_virtual")[rows] = np.einsum("ij,ij->i", axes, F + K[:, None] * (X - X_d))
