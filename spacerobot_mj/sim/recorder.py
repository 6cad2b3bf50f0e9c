"""Recording the ground truth: the raw state of each step, and the truth channels derived from it per block.

Per step the loop has the recorder copy what must be copied in time: MuJoCo's ``sensordata`` (every ground-truth
sensor of the MJCF, including the frames of the tracked points), ``qpos`` (for re-rendering) and the fixture's
state. The truth channels (:data:`TRUTH_CHANNELS`) are then derived vectorised per block
(:meth:`TruthRecorder.derive`) into arrays the caller owns (the run's trajectory buffers): this package knows
neither the trajectory, nor the reference, nor the controller.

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
from .angles import clockwise_angle, near
from .clearance import WALL_SENSORS
from .hole import CONTACT_STATES  # noqa: F401  (the values of contact_state)
from .mjcf import _id, hole_opening

STUCK_SPEED_M_S = 1e-3  # |plug speed along n| below this counts as not moving [m/s]
PUSHED_N = 1.0  # |F_meas| above this counts as pushed [N]

__all__ = ["CONTACT_STATES", "FIXTURE_CHANNELS", "TRUTH_CHANNELS", "TruthRecorder"]

#: the channels :meth:`TruthRecorder.derive` writes per block (``contact_state`` only in the clearance hole)
TRUTH_CHANNELS = (
    "X", "X_dot", "X_ddot", "F_meas", "F_contact", "contact_norm", "plug_speed", "F_meas_sensed", "momentum",
    "true.q_theta", "true.q_theta_dot", "true.wrist_force", "true.wrist_torque", "plug_lateral", "plug_tilt",
    "in_hole", "F_lock", "F_resist",
)  # fmt: skip
#: the channels :meth:`TruthRecorder.fixture` writes per step: the hole fixture's state
FIXTURE_CHANNELS = ("F_friction_target", "plug_depth", "engaged")

_SENSORS = (
    "theta0_pos", "theta0_vel", "plug_tip_in_carrier", "gripper_in_carrier", "plug_quat_in_carrier",
    "gripper_quat_in_carrier", "carrier_quat", "plug_tip_linvel", "gripper_linvel", "o1_linvel", "plug_angvel",
    "gripper_angvel", "carrier_angvel", "plug_tip_linacc", "gripper_linacc", "o1_linacc", "plug_angacc",
    "gripper_angacc", "carrier_angacc", "wrist_force", "wrist_torque", "plug_contact", "hole_out_axis",
    "system_com_vel", "plug_tip_in_mouth",
)  # fmt: skip


def _perp(r: np.ndarray) -> np.ndarray:
    """z x r for rows of planar vectors r (n, 2): (-r_y, r_x)."""
    return np.stack([-r[:, 1], r[:, 0]], axis=1)


class TruthRecorder:
    """Raw ground truth of a run and its truth channels (see the module docstring).

    Args:
        plant: the run's :class:`~.plant.Plant` (its model, data and fixture state are read).
        tracked_tip: per stage, whether the tracked point is the plug tip (else the gripper).
        axes: per stage, the task axis n in X coordinates, ``(stages, 4)``.
        out: channel name -> the caller's array of all rows (``(capacity, ...)``), for every name of
            :data:`TRUTH_CHANNELS` and :data:`FIXTURE_CHANNELS` (and ``contact_state`` when
            :attr:`has_contact_state`).
        qpos: ``(capacity, nq)``, the caller's array of the recorded qpos.
        ring_rows: raw rows held between two :meth:`derive` calls.
    """

    def __init__(self, plant: Any, tracked_tip: np.ndarray, axes: np.ndarray, out: dict[str, np.ndarray],
                 qpos: np.ndarray, ring_rows: int):  # fmt: skip
        m, ix = plant.model, plant.ix
        self.plant, self.out, self.ring_rows = plant, out, ring_rows
        a = {n: int(m.sensor_adr[_id(m, mujoco.mjtObj.mjOBJ_SENSOR, n, "sensor", m.nsensor)]) for n in _SENSORS}
        self._a = a
        self._walls = _wall_sensors(m)
        self._sens = np.full((ring_rows, m.nsensordata), np.nan)
        self._v_sens, self._v_qpos = plant.data.sensordata, plant.data.qpos
        self._qpos = qpos
        self._target, self._depth, self._engaged = (out[n] for n in FIXTURE_CHANNELS)
        self._tip = np.asarray(tracked_tip, dtype=bool)
        self._axes = np.asarray(axes, dtype=float)
        self._mass = float(m.body_subtreemass[ix.body_carrier])
        d = plant.data
        R0 = d.xmat[ix.body_carrier].reshape(3, 3)
        # The hole is fixed on the carrier: its outward axis in the carrier frame is a constant.
        self._hole_out_carrier = (R0.T @ d.site_xmat[ix.site_mouth].reshape(3, 3)[:, 1])[:2]
        inward = -self._hole_out_carrier
        self._hole_angle = float(np.arctan2(inward[0], inward[1]))  # clockwise from the carrier's y, as theta_t
        self.opening = hole_opening(m, plant.spec)
        self._lock = np.zeros(len(qpos))  # the hole lock's force on the plug along the outward axis, per step [N]
        self.P0 = plant.momentum().copy()
        self.derived = 0  # rows whose channels are derived

    @property
    def has_contact_state(self) -> bool:
        """The model has the clearance hole's wall sensors: ``contact_state`` is derived too."""
        return self._walls is not None

    # -- per step ------------------------------------------------------------------------------
    def snapshot(self, k: int) -> None:
        """Step ``k``'s raw ground truth as the robot sensed it (MuJoCo's forward pass of this state), taken before
        anything of this step (the actuators, the fixture) touches the data."""
        if k - self.derived >= self.ring_rows:
            raise RuntimeError(f"step {k}: rows from {self.derived} on were never derived (ring of {self.ring_rows})")
        self._qpos[k] = self._v_qpos
        self._sens[k % self.ring_rows] = self._v_sens

    def fixture(self, k: int) -> None:
        """Step ``k``'s fixture state, once the plant has run the fixture on it (after ``actuate``)."""
        fr = self.plant.fixture_state
        self._target[k] = fr.target_n if fr.engaged else 0.0
        self._depth[k] = fr.depth_m
        self._engaged[k] = fr.engaged
        self._lock[k] = fr.lock_n

    # -- per block -----------------------------------------------------------------------------
    def derive(self, k0: int, k1: int, stage: np.ndarray, sensed_wrist_force: np.ndarray | None = None) -> None:
        """Derive the truth channels of rows [k0, k1) (``stage``: their stage indices; ``sensed_wrist_force``: the
        wrist force the controller was given in those rows, ``(k1 - k0, 2)``, None where it was the true one)."""
        if k1 <= k0:
            return
        sd = self._sens[np.arange(k0, k1) % self.ring_rows]
        axes = self._axes[stage]
        tip = self._tip[stage][:, None]
        out = self._pose(sd, tip)
        theta_plug = out.pop("theta_plug")
        out.update(self._forces(sd, theta_plug, axes, sensed_wrist_force))
        out["plug_speed"] = np.einsum("ij,ij->i", out["X_dot"], axes)
        out.update(self._in_hole(sd, k0, k1, theta_plug, axes, out["F_contact"]))
        out["momentum"] = self._mass * self._s(sd, "system_com_vel", 2) - self.P0
        if self._walls is not None:
            n_walls = (sd[:, self._walls[0]] > 0).astype(int) + (sd[:, self._walls[1]] > 0).astype(int)
            jammed = (n_walls == 2) & (np.abs(out["plug_speed"]) < STUCK_SPEED_M_S) & (np.abs(out["F_meas"]) > PUSHED_N)
            out["contact_state"] = np.where(jammed, 3, n_walls).astype(float)
        rows = slice(k0, k1)
        for key, v in out.items():
            self.out[key][rows] = v
        self.derived = k1

    def _in_hole(self, sd: np.ndarray, k0: int, k1: int, theta_plug: np.ndarray, axes: np.ndarray,
                 F_contact: np.ndarray) -> dict[str, np.ndarray]:  # fmt: skip
        """Where the plug is against the hole: the tip's lateral offset from the axis (the mouth frame's x), the plug
        axis's tilt from the hole axis (clockwise, as theta_t), whether the tip is in the hole
        (:class:`~.hole.HoleOpening`), and the hole's resistance along n: the lock's force and, with the contact
        force, the whole of it."""
        tip = self._a["plug_tip_in_mouth"]
        lateral, depth = sd[:, tip], -sd[:, tip + 1]
        tilt = np.angle(np.exp(1j * (theta_plug - self._hole_angle)))  # wrapped to (-pi, pi]
        along_n = axes[:, 1:3] @ self._hole_out_carrier  # the outward axis's component along n (-1 inserting)
        F_lock = self._lock[k0:k1] * along_n
        return {
            "plug_lateral": lateral,
            "plug_tilt": tilt,
            "in_hole": self.opening.inside(depth, lateral, tilt).astype(float),
            "F_lock": F_lock,
            "F_resist": F_contact + F_lock,
        }

    def _s(self, sd: np.ndarray, name: str, width: int) -> np.ndarray:
        a = self._a[name]
        return sd[:, a : a + width]

    def _pose(self, sd: np.ndarray, tip: np.ndarray) -> dict[str, np.ndarray]:
        """X, X_dot, X_ddot of the tracked point in the carrier frame (module docstring), the true joint state and
        the plug's clockwise angle ``theta_plug`` (the wrist sensor's frame)."""
        s = self._s
        q, qd = s(sd, "theta0_pos", 4), s(sd, "theta0_vel", 4)
        # The tracked point P and frame: the plug tip and the plug, or the gripper and link 3.
        rho = np.where(tip, s(sd, "plug_tip_in_carrier", 2), s(sd, "gripper_in_carrier", 2))
        branch = q[:, 1] + q[:, 2] + q[:, 3]
        qp, qg, qc = s(sd, "plug_quat_in_carrier", 4), s(sd, "gripper_quat_in_carrier", 4), s(sd, "carrier_quat", 4)
        theta_plug = near(clockwise_angle(qp[:, 0], qp[:, 3]), branch)
        theta_t = np.where(tip[:, 0], theta_plug, near(clockwise_angle(qg[:, 0], qg[:, 3]), branch))
        phi0 = -clockwise_angle(qc[:, 0], qc[:, 3])  # the carrier's counter-clockwise attitude
        c, si = np.cos(phi0)[:, None], np.sin(phi0)[:, None]
        w0 = s(sd, "carrier_angvel", 3)[:, 2:3]
        al0 = s(sd, "carrier_angacc", 3)[:, 2:3]

        def to_carrier(v: np.ndarray) -> np.ndarray:  # R0^T v for rows of world vectors (n, 2)
            return np.concatenate([c * v[:, :1] + si * v[:, 1:2], -si * v[:, :1] + c * v[:, 1:2]], axis=1)

        v_rel = np.where(tip, s(sd, "plug_tip_linvel", 2), s(sd, "gripper_linvel", 2)) - s(sd, "o1_linvel", 2)
        a_rel = np.where(tip, s(sd, "plug_tip_linacc", 2), s(sd, "gripper_linacc", 2)) - s(sd, "o1_linacc", 2)
        rho_dot = to_carrier(v_rel) - w0 * _perp(rho)
        rho_ddot = to_carrier(a_rel) - 2.0 * w0 * _perp(rho_dot) - al0 * _perp(rho) + w0**2 * rho
        w_t = np.where(tip, s(sd, "plug_angvel", 3)[:, 2:3], s(sd, "gripper_angvel", 3)[:, 2:3])
        al_t = np.where(tip, s(sd, "plug_angacc", 3)[:, 2:3], s(sd, "gripper_angacc", 3)[:, 2:3])
        return {
            "X": np.column_stack([q[:, 0], rho, theta_t]),
            "X_dot": np.column_stack([qd[:, 0], rho_dot, -(w_t - w0)]),
            "X_ddot": np.column_stack([-al0, rho_ddot, -(al_t - al0)]),
            "true.q_theta": q,
            "true.q_theta_dot": qd,
            "theta_plug": theta_plug,
        }

    def _forces(self, sd: np.ndarray, theta_plug: np.ndarray, axes: np.ndarray,
                sensed_wrist_force: np.ndarray | None) -> dict[str, np.ndarray]:  # fmt: skip
        """The wrist force along n (true and sensed: the sensor's own, the plug's, frame rotated into the carrier
        frame), the wrist sensor's raw values, and the contact force on the plug."""
        s = self._s
        fw = np.ascontiguousarray(s(sd, "wrist_force", 2))
        F_meas = np.empty(len(sd))
        wrist_force_along_rows(fw, theta_plug, axes, F_meas)
        sensed = fw if sensed_wrist_force is None else np.ascontiguousarray(sensed_wrist_force)
        F_sensed = np.empty(len(sd))
        wrist_force_along_rows(sensed, theta_plug, axes, F_sensed)
        ct = self._a["plug_contact"]
        f_contact = sd[:, ct + 1 : ct + 4]
        axial = np.where(sd[:, ct] > 0, np.einsum("ij,ij->i", f_contact, s(sd, "hole_out_axis", 3)), 0.0)
        return {
            "F_meas": F_meas,
            "F_meas_sensed": F_sensed,
            # Contact force on the plug along n (the hole's outward axis is -n for insertion).
            "F_contact": axial * (axes[:, 1:3] @ self._hole_out_carrier),
            "contact_norm": np.linalg.norm(f_contact, axis=1),
            "true.wrist_force": fw,
            "true.wrist_torque": s(sd, "wrist_torque", 3)[:, 2],
        }


def _wall_sensors(m: mujoco.MjModel) -> list[int] | None:
    """The sensordata addresses of the clearance hole's wall contacts (sim/clearance.py), None in the pad hole."""
    walls = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n) for n in WALL_SENSORS]
    return [int(m.sensor_adr[i]) for i in walls] if min(walls) >= 0 else None
