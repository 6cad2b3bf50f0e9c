"""The spatial run's recording: raw MjData rows copied per step, the channels derived once at the end.

Per control step it copies what it needs (sensordata, qpos, the carrier's and the gripper's rotation, the fixture's
state, the torques, the controller's ``state()``) into pre-allocated arrays; :meth:`SpatialRecorder.arrays` derives
the channels of docs/metrics.md ("The spatial robot") from them with vectorised numpy. It also gives the run loop,
per step, what the testbed's compliant reference is driven by (:meth:`SpatialRecorder.compliance_inputs`).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from ..controllers.spatial_interface import N_TORQUES

__all__ = ["SpatialRecorder", "rotation_log"]


def rotation_log(R: np.ndarray) -> np.ndarray:
    """log of rotation matrices (..., 3, 3) as rotation vectors (..., 3) [rad] (the inverse of Rodrigues' formula;
    accurate near the identity, where every error of a run lives, and for angles below pi - 1e-6)."""
    w = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], axis=-1)
    c = np.clip((np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    s = 0.5 * np.linalg.norm(w, axis=-1)  # sin(angle)
    angle = np.arctan2(s, c)
    small = angle < 1e-6
    k = np.where(small, 0.5, angle / (2.0 * np.where(small, 1.0, s)))
    return k[..., None] * w


def _quat_to_mat(q: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of quaternions (n, 4) (w, x, y, z)."""
    w, x, y, z = (q[:, i] for i in range(4))
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)  # fmt: skip


class SpatialRecorder:
    """One row per control step of a spatial run (module docstring)."""

    def __init__(self, n: int, plant: Any):
        self.plant, self.n = plant, n
        m, ix = plant.model, plant.ix

        def sadr(name: str) -> int:
            i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if i < 0:
                raise KeyError(f"sensor {name!r} missing from the spatial model")
            return int(m.sensor_adr[i])

        self._adr = {k: sadr(k) for k in ("plug_tip_in_carrier", "plug_quat_in_carrier", "gripper_in_carrier",
                                          "system_com_vel", "plug_tip_linvel", "plug_angvel", "o1_linvel",
                                          "carrier_angvel")}  # fmt: skip
        self._mass = float(m.body_subtreemass[ix.body_carrier])
        self.sens = np.zeros((n, m.nsensordata))
        self.qpos = np.zeros((n, m.nq))
        self.R0 = np.zeros((n, 3, 3))
        self.R_grip = np.zeros((n, 3, 3))
        self.tau = np.zeros((n, N_TORQUES))
        self.tau_cmd = np.zeros((n, N_TORQUES))
        self.fix = np.zeros((n, 4))  # depth [m], engaged, slip speed [m/s], friction target [N]
        self.s = np.zeros(n)  # the testbed's admittance offset along n [m]
        self.ctrl: dict[str, np.ndarray] = {}
        self._grip = ix.site_gripper
        self._vel_site, self._vel_o1 = np.zeros(6), np.zeros(6)
        self._tip_site = ix.site_tip

    def compliance_inputs(self, wrist_force: np.ndarray, tracked: str, n: np.ndarray) -> tuple[float, float]:
        """The sensed wrist force along n (the wrist frame rotated into the carrier frame) [N] and the tracked
        point's true speed along n relative to the carrier [m/s], from this step's MjData."""
        m, d = self.plant.model, self.plant.data
        R0 = d.xmat[self.plant.ix.body_carrier].reshape(3, 3)
        Rg = d.site_xmat[self._grip].reshape(3, 3)
        n_w = R0 @ n
        F = float(n_w @ (Rg @ wrist_force))
        site = self._tip_site if tracked == "plug_tip" else self._grip
        vs, vo = self._vel_site, self._vel_o1
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, site, vs, 0)  # (rot, lin), world frame
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, self.plant.ix.site_o1, vo, 0)
        r = d.site_xpos[site] - d.site_xpos[self.plant.ix.site_o1]
        return F, float(n_w @ (vs[3:] - vo[3:] - _cross(vo[:3], r)))

    def record(self, k: int, tau_cmd: np.ndarray, tau: np.ndarray, s: float, state: Any) -> None:
        d, plant = self.plant.data, self.plant
        self.sens[k] = d.sensordata
        self.qpos[k] = d.qpos
        self.R0[k] = d.xmat[plant.ix.body_carrier].reshape(3, 3)
        self.R_grip[k] = d.site_xmat[self._grip].reshape(3, 3)
        self.tau[k], self.tau_cmd[k], self.s[k] = tau, tau_cmd, s
        fr = plant.fixture_state
        self.fix[k] = fr.depth_m, fr.engaged, fr.slip_speed_m_s, fr.target_n if fr.engaged else 0.0
        if isinstance(state, dict):
            for key, v in state.items():
                arr = np.asarray(v, dtype=float)
                buf = self.ctrl.get(key)
                if buf is None:
                    buf = self.ctrl[key] = np.full((self.n, *arr.shape), np.nan)
                if buf.shape[1:] == arr.shape:
                    buf[k] = arr

    def arrays(self, rows: int, table: Any, lifted: dict, axes: np.ndarray, tracked: np.ndarray) -> dict:
        """The channels of the first ``rows`` steps: ``table`` the reference table, ``lifted`` its 3-D rows,
        ``axes`` n per stage (carrier frame), ``tracked`` (n_stages,) True where a stage tracks the plug tip."""
        r = slice(0, rows)
        S, a, ix = self.sens[r], self._adr, self.plant.ix
        stage = table.stage[r]
        tip = tracked[stage]
        R0, R_grip = self.R0[r], self.R_grip[r]
        R_tip = _quat_to_mat(S[:, a["plug_quat_in_carrier"] : a["plug_quat_in_carrier"] + 4])
        R_grip_c = np.einsum("nji,njk->nik", R0, R_grip)
        R = np.where(tip[:, None, None], R_tip, R_grip_c)
        p = np.where(tip[:, None], S[:, a["plug_tip_in_carrier"] : a["plug_tip_in_carrier"] + 3],
                     S[:, a["gripper_in_carrier"] : a["gripper_in_carrier"] + 3])  # fmt: skip
        n = axes[stage]
        p_d = lifted["p_d"][r]
        p_c = p_d + n * self.s[r, None]
        wf = S[:, ix.sensor_wrist_force : ix.sensor_wrist_force + 3]
        F_meas = np.einsum("ni,nij,nj->n", n, R_grip_c, wf)
        P = self._mass * S[:, a["system_com_vel"] : a["system_com_vel"] + 3]
        c = ix.sensor_contact
        out = {
            "t": table.t[r], "stage": stage.astype(float), "X_d": table.X_d[r], "X_d_dot": table.X_d_dot[r],
            "attitude": R0, "attitude_d": lifted["R0_d"][r], "p": p, "p_d": p_d, "p_c": p_c, "R": R,
            "R_d": lifted["R_d"][r],
            "e_attitude": rotation_log(np.einsum("nji,njk->nik", lifted["R0_d"][r], R0)),
            "e_position": p - p_c, "e_position_d": p - p_d,
            "e_orientation": rotation_log(np.einsum("nij,nkj->nik", R, lifted["R_d"][r])),
            "F_yd": table.F_yd[r], "F_meas": F_meas, "F_meas_sensed": F_meas.copy(),
            "plug_depth": self.fix[r, 0], "engaged": self.fix[r, 1], "plug_speed": self.fix[r, 2],
            "tip_radial": np.hypot(S[:, ix.sensor_tip_in_mouth], S[:, ix.sensor_tip_in_mouth + 2]),
            "F_friction_target": self.fix[r, 3], "contact_norm": np.linalg.norm(S[:, c + 1 : c + 4], axis=1),
            "tau": self.tau[r], "tau_cmd": self.tau_cmd[r], "momentum": P - self.plant.P0,
            "carrier_rate": self._gyro(S), "wrist_force": wf,
            "wrist_torque": S[:, ix.sensor_wrist_torque : ix.sensor_wrist_torque + 3],
            "qpos": self.qpos[r], "s": self.s[r],
        }  # fmt: skip
        out.update({f"controller.{k}": v[r] for k, v in self.ctrl.items()})
        return out

    def _gyro(self, S: np.ndarray) -> np.ndarray:
        i = mujoco.mj_name2id(self.plant.model, mujoco.mjtObj.mjOBJ_SENSOR, "carrier_gyro")
        adr = int(self.plant.model.sensor_adr[i])
        return S[:, adr : adr + 3]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b of two 3-vectors (np.cross costs ~20 µs a call)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
