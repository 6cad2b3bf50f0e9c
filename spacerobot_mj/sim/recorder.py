"""Recording a run: the raw ground truth of each step, and the recorded channels derived from it in blocks.

Per step the loop hands over what must be copied in time: MuJoCo's ``sensordata`` (every ground-truth
sensor of the MJCF, including the frames of the tracked points), ``qpos`` (for re-rendering), the commanded
torque, the fixture's state and the controller's ``state()``. The channels of
:data:`spacerobot_mj.core.trajectory.CHANNELS` are then derived vectorised per block (:meth:`Recorder.flush`).

Ground truth is read from MuJoCo, never from the controller's analytic model: the task pose X of the tracked
point (the plug tip B_t, or the gripper) from sites relative to O1, its rate and acceleration from MuJoCo's
frame velocity and acceleration sensors, expressed in the rotating carrier frame (docs/model.md):

    rho_dot  = R0^T (v_P - v_O1) - w0 x rho
    rho_ddot = R0^T (a_P - a_O1) - 2 w0 x rho_dot - alpha0 x rho + w0^2 rho

with w0, alpha0 the carrier's counter-clockwise angular velocity and acceleration, and theta_Bt the tracked
frame's clockwise angle relative to the carrier (Liu & Chen 2023, eq. 4 conventions).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from ..controllers.base import wrist_force_along_rows
from ..core.state_log import ControllerStateError, StateLog
from ..core.trajectory import CONTROLLER_PREFIX, Trajectory
from .angles import clockwise_angle, near
from .clearance import WALL_SENSORS
from .hole import CONTACT_STATES  # noqa: F401  (the values of contact_state)
from .mjcf import _id

STUCK_SPEED_M_S = 1e-3  # |plug speed along n| below this counts as not moving [m/s]
PUSHED_N = 1.0  # |F_meas| above this counts as pushed [N]

__all__ = ["BLOCK_STEPS", "CONTACT_STATES", "ControllerStateError", "Recorder"]

BLOCK_STEPS = 250  # rows derived and handed to the sinks at a time (0.25 s at 1 kHz), and the raw ring size

_SENSORS = (
    "theta0_pos", "theta0_vel", "plug_tip_in_carrier", "gripper_in_carrier", "plug_quat_in_carrier",
    "gripper_quat_in_carrier", "carrier_quat", "plug_tip_linvel", "gripper_linvel", "o1_linvel", "plug_angvel",
    "gripper_angvel", "carrier_angvel", "plug_tip_linacc", "gripper_linacc", "o1_linacc", "plug_angacc",
    "gripper_angacc", "carrier_angacc", "wrist_force", "wrist_torque", "plug_contact", "hole_out_axis",
    "system_com_vel",
)  # fmt: skip
_SENSED = ("q_theta", "q_theta_dot", "wrist_force", "wrist_torque")


def _perp(r: np.ndarray) -> np.ndarray:
    """z x r for rows of planar vectors r (n, 2): (-r_y, r_x)."""
    return np.stack([-r[:, 1], r[:, 0]], axis=1)


class Recorder:
    """Raw rows of a run and their derivation into a :class:`Trajectory` (see the module docstring)."""

    def __init__(self, plant: Any, traj: Trajectory, ref_table: Any, scenario: Any):
        m, ix = plant.model, plant.ix
        self.plant, self.traj, self.ref, self.scenario = plant, traj, ref_table, scenario
        a = {n: int(m.sensor_adr[_id(m, mujoco.mjtObj.mjOBJ_SENSOR, n, "sensor", m.nsensor)]) for n in _SENSORS}
        self._a = a
        # The clearance hole's wall contacts (sim/clearance.py), for the contact state: absent in the pad hole.
        walls = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in WALL_SENSORS]
        self._walls = [int(m.sensor_adr[i]) for i in walls] if min(walls) >= 0 else None
        if self._walls is not None:
            traj.add_channel("contact_state", (), "-")
        self._sens = np.full((BLOCK_STEPS, m.nsensordata), np.nan)
        self._v_sens, self._v_qpos = plant.data.sensordata, plant.data.qpos
        traj.qpos = np.full((traj.capacity, m.nq), np.nan)
        self._qpos = traj.qpos
        self._tau_cmd = traj.buffer("tau_cmd")
        self._tau = traj.buffer("tau")
        self._sensed = {n: traj.buffer("sensed." + n) for n in _SENSED}
        self.sensed_given = False  # sensed.* recorded per step (a sensor model), else equal to the true values
        self._target = traj.buffer("F_friction_target")
        self._depth = traj.buffer("plug_depth")
        self._engaged = traj.buffer("engaged")
        self._tip = np.array([s.tracked == "plug_tip" for s in scenario.stages])
        self._axes = np.array([s.axis for s in scenario.stages], dtype=float)
        self._mass = float(m.body_subtreemass[ix.body_carrier])
        d = plant.data
        R0 = d.xmat[ix.body_carrier].reshape(3, 3)
        # The hole is fixed on the carrier: its outward axis in the carrier frame is a constant.
        self._hole_out_carrier = (R0.T @ d.site_xmat[ix.site_mouth].reshape(3, 3)[:, 1])[:2]
        self.P0 = plant.momentum().copy()
        self._state = StateLog(traj, BLOCK_STEPS)  # the controller.<key> channels
        self.rows = 0  # raw rows recorded
        self.flushed = 0  # rows whose channels are derived

    # -- per step ------------------------------------------------------------------------------
    def record_sensed(self, k: int, obs: Any) -> None:
        """What the controller was given at step ``k`` (called only when a sensor model is on)."""
        s = self._sensed
        s["q_theta"][k] = obs.q_theta
        s["q_theta_dot"][k] = obs.q_theta_dot
        s["wrist_force"][k] = obs.wrist_force
        s["wrist_torque"][k] = obs.wrist_torque
        self.sensed_given = True

    def snapshot(self, k: int) -> None:
        """Step ``k``'s raw ground truth as the robot sensed it (MuJoCo's forward pass of this state), taken before
        anything of this step (the actuators, the fixture) touches the data."""
        if k - self.flushed >= BLOCK_STEPS:
            self.flush()
        self._qpos[k] = self._v_qpos
        self._sens[k % BLOCK_STEPS] = self._v_sens

    def record(self, k: int, tau_cmd: np.ndarray, tau_applied: np.ndarray, state: Any) -> None:
        """Step ``k``'s torque command, the torque sent to the actuators, the fixture's state and the controller's
        state (after :meth:`snapshot`)."""
        self._tau_cmd[k] = tau_cmd
        self._tau[k] = tau_applied
        fr = self.plant.fixture_state
        self._target[k] = fr.target_n if fr.engaged else 0.0
        self._depth[k] = fr.depth_m
        self._engaged[k] = fr.engaged
        self._state.record(k, state)
        self.rows = k + 1

    # -- per block -----------------------------------------------------------------------------
    def flush(self) -> tuple[int, int]:
        """Derive the recorded channels of the rows not yet derived; returns that row range."""
        k0, k1 = self.flushed, self.rows
        if k1 <= k0:
            return k0, k0
        self._state.flush(k1)  # the controller's channels first: F_virtual below reads its gains
        T, R, a = self.traj, self.ref, self._a
        rows = slice(k0, k1)
        sd = self._sens[np.arange(k0, k1) % BLOCK_STEPS]
        stage = R.stage[rows]
        axes = self._axes[stage]
        tip = self._tip[stage][:, None]

        def s(name: str, width: int) -> np.ndarray:
            return sd[:, a[name] : a[name] + width]

        q, qd = s("theta0_pos", 4), s("theta0_vel", 4)
        # The tracked point P and frame: the plug tip and the plug, or the gripper and link 3.
        rho = np.where(tip, s("plug_tip_in_carrier", 2), s("gripper_in_carrier", 2))
        branch = q[:, 1] + q[:, 2] + q[:, 3]
        qp, qg, qc = s("plug_quat_in_carrier", 4), s("gripper_quat_in_carrier", 4), s("carrier_quat", 4)
        theta_plug = near(clockwise_angle(qp[:, 0], qp[:, 3]), branch)
        theta_t = np.where(tip[:, 0], theta_plug, near(clockwise_angle(qg[:, 0], qg[:, 3]), branch))
        phi0 = -clockwise_angle(qc[:, 0], qc[:, 3])  # the carrier's counter-clockwise attitude
        c, si = np.cos(phi0)[:, None], np.sin(phi0)[:, None]
        w0 = s("carrier_angvel", 3)[:, 2:3]
        al0 = s("carrier_angacc", 3)[:, 2:3]

        def to_carrier(v: np.ndarray) -> np.ndarray:  # R0^T v for rows of world vectors (n, 2)
            return np.concatenate([c * v[:, :1] + si * v[:, 1:2], -si * v[:, :1] + c * v[:, 1:2]], axis=1)

        v_rel = np.where(tip, s("plug_tip_linvel", 2), s("gripper_linvel", 2)) - s("o1_linvel", 2)
        a_rel = np.where(tip, s("plug_tip_linacc", 2), s("gripper_linacc", 2)) - s("o1_linacc", 2)
        rho_dot = to_carrier(v_rel) - w0 * _perp(rho)
        rho_ddot = to_carrier(a_rel) - 2.0 * w0 * _perp(rho_dot) - al0 * _perp(rho) + w0**2 * rho
        w_t = np.where(tip, s("plug_angvel", 3)[:, 2:3], s("gripper_angvel", 3)[:, 2:3])
        al_t = np.where(tip, s("plug_angacc", 3)[:, 2:3], s("gripper_angacc", 3)[:, 2:3])
        X = np.column_stack([q[:, 0], rho, theta_t])
        X_dot = np.column_stack([qd[:, 0], rho_dot, -(w_t - w0)])
        X_ddot = np.column_stack([-al0, rho_ddot, -(al_t - al0)])

        # The wrist force sensor in its own (the plug's) frame, rotated into the carrier frame, along n.
        fw = np.ascontiguousarray(s("wrist_force", 2))
        F_meas = np.empty(k1 - k0)
        wrist_force_along_rows(fw, theta_plug, axes, F_meas)
        true = {"q_theta": q, "q_theta_dot": qd, "wrist_force": fw, "wrist_torque": s("wrist_torque", 3)[:, 2]}
        sensed = {n: (self._sensed[n][rows] if self.sensed_given else true[n]) for n in _SENSED}
        F_sensed = np.empty(k1 - k0)
        wrist_force_along_rows(np.ascontiguousarray(sensed["wrist_force"]), theta_plug, axes, F_sensed)
        ct = a["plug_contact"]
        f_contact = sd[:, ct + 1 : ct + 4]
        axial = np.where(sd[:, ct] > 0, np.einsum("ij,ij->i", f_contact, s("hole_out_axis", 3)), 0.0)
        dot = lambda u, v: np.einsum("ij,ij->i", u, v)  # noqa: E731
        out = {
            "t": R.t[rows],
            "stage": stage,
            "X": X,
            "X_dot": X_dot,
            "X_ddot": X_ddot,
            "X_d": R.X_d[rows],
            "X_d_dot": R.X_d_dot[rows],
            "X_d_ddot": R.X_d_ddot[rows],
            "F_yd": R.F_yd[rows],
            "F_meas": F_meas,
            # Contact force on the plug along n (the hole's outward axis is -n for insertion).
            "F_contact": axial * (axes[:, 1:3] @ self._hole_out_carrier),
            "contact_norm": np.linalg.norm(f_contact, axis=1),
            "plug_speed": dot(X_dot, axes),
            "F_meas_sensed": F_sensed,
            "tau": np.clip(T.buffer("tau")[rows], self.plant.ctrl_lo, self.plant.ctrl_hi),
            "momentum": self._mass * s("system_com_vel", 2) - self.P0,
            **{"true." + n: v for n, v in true.items()},
            **{"sensed." + n: v for n, v in sensed.items()},
        }
        if self._walls is not None:
            n_walls = (sd[:, self._walls[0]] > 0).astype(int) + (sd[:, self._walls[1]] > 0).astype(int)
            jammed = (n_walls == 2) & (np.abs(out["plug_speed"]) < STUCK_SPEED_M_S) & (np.abs(F_meas) > PUSHED_N)
            out["contact_state"] = np.where(jammed, 3, n_walls).astype(float)
        gains = [T.controller(g) for g in ("M_Bt", "B_Bt", "K_Bt")]
        if all(g is not None for g in gains):
            M, B, K = (T.buffer(CONTROLLER_PREFIX + g)[rows] for g in ("M_Bt", "B_Bt", "K_Bt"))
            # Liu & Chen 2023, eq. 6, along n: F_Bt = M_Bt (X_ddot - X_d_ddot) + B_Bt (X_dot - X_d_dot) + K_Bt (X - X_d)
            F = M[:, None] * (X_ddot - out["X_d_ddot"]) + B[:, None] * (X_dot - out["X_d_dot"])
            out["F_virtual"] = dot(axes, F + K[:, None] * (X - out["X_d"]))
        for key, v in out.items():
            T.buffer(key)[rows] = v
        T.length = k1
        self.flushed = k1
        return k0, k1
