"""The reward: tracking error against X_c, force error beyond the physical floor, torque, success and failure.

Per step, on the state the step reached (ground truth from MuJoCo's sensors: the reward may see what the
observation may not)::

    r = - tracking * |(X_c - X) / spec|          (X_c: the base controller's compliant reference; X_d if it has none)
        - force    * max(|F_yd - F_meas| - floor, 0) / 1 N   (only while the plug is engaged in the hole)
        - torque   * sum((tau / tau_max)^2)      (tau: the applied, clipped torque)
        + success                                (once, on the last step of a successful run)
        - failure                                (once, on the step that ends the run by a failure)

``spec`` is the accuracy of Liu & Chen 2023, sec. 1 (1e-3 rad, 1e-3 m): a tracking term of 1 is one spec
tolerance. F_meas is the true wrist force along the task axis n (as in metrics.json's ``force_n``); the floor is
|F_yd - F_friction| while the plug slides (no controller can push with less error than the friction lets
through, docs/metrics.md), 0 while it is held or free. X is the task pose of the tracked point (the plug tip or
the gripper) relative to O1 in the carrier frame. Both are derived as the recorder derives its X and F_meas, on one
row: the frame angle on the joint-angle branch by :mod:`spacerobot_mj.sim.angles`, the wrist force along n by the
recorder's kernel (``wrist_force_along_rows``); the reward sees the values metrics.json is computed from, to the bit
(tests/test_gym.py checks them row by row).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..controllers.base import wrist_force_along_rows
from ..core.metrics import SLIDING_SPEED_M_S, SPEC_ANGLE_RAD, SPEC_POSITION_M
from ..sim.angles import clockwise_angle, near

__all__ = ["RewardConfig", "TruthProbe"]


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the reward terms (module docstring); ``gymnasium.make(..., reward={...})`` sets any of them.

    Attributes:
        tracking: per spec tolerance of |(X_c - X) / spec| [1/-].
        force: per newton of force error beyond the floor [1/N].
        torque: per unit of sum((tau / tau_max)^2) [-].
        success: bonus on the last step of a successful run [-].
        failure: penalty on the step that ends a run by a failure (force_limit, diverged, controller_error) [-].
    """

    tracking: float = 0.01
    force: float = 0.1
    torque: float = 0.0
    success: float = 100.0
    failure: float = 100.0

    @classmethod
    def of(cls, value: RewardConfig | dict | None) -> RewardConfig:
        """A config from itself, None (the defaults) or a table of weights (unknown keys: one ValueError)."""
        if value is None or isinstance(value, RewardConfig):
            return value or cls()
        valid = [f.name for f in fields(cls)]
        bad = [k for k in value if k not in valid]
        if bad:
            raise ValueError(f"reward: unknown term {bad[0]!r}; valid: {', '.join(valid)}")
        for k, v in value.items():
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise ValueError(f"reward.{k}: expected a finite number, got {v!r}")
        return cls(**{k: float(v) for k, v in value.items()})


class TruthProbe:
    """The ground truth the reward needs, read from one plant's MuJoCo sensors (addresses resolved once)."""

    def __init__(self, plant: Any):
        m = plant.model
        self.plant, self._sd = plant, plant.data.sensordata
        adr = lambda name: int(m.sensor(name).adr[0])  # noqa: E731
        self._q = adr("theta0_pos")
        self._tip, self._grip = adr("plug_tip_in_carrier"), adr("gripper_in_carrier")
        self._tip_q, self._grip_q = adr("plug_quat_in_carrier"), adr("gripper_quat_in_carrier")
        wf = adr("wrist_force")
        self._fw = self._sd[None, wf : wf + 2]  # a block of one row: the wrist force (fx, fy) of this step [N]
        self._theta_plug, self._out = np.empty(1), np.empty(1)
        self._lo, self._hi = plant.ctrl_lo, plant.ctrl_hi
        self._depth = plant.fixture_state.depth_m if plant.fixture_state is not None else 0.0

    def X(self, tracked: str) -> list[float]:
        """The task pose [theta0, x, y, theta_t] [rad, m, m, rad] of the tracked point (Liu & Chen 2023, eq. 4)."""
        sd, q = self._sd, self._q
        p, quat = (self._tip, self._tip_q) if tracked == "plug_tip" else (self._grip, self._grip_q)
        return [float(sd[q]), float(sd[p]), float(sd[p + 1]), self._theta(quat)]

    def _theta(self, quat: int) -> float:
        """The clockwise angle [rad] relative to the carrier of the frame whose quaternion is at ``quat``, on the
        branch of theta1 + theta2 + theta3 (TruthRecorder.derive)."""
        sd, q = self._sd, self._q
        branch = float(sd[q + 1]) + float(sd[q + 2]) + float(sd[q + 3])
        return float(near(clockwise_angle(float(sd[quat]), float(sd[quat + 3])), branch))

    def wrist_force_along(self, axis: np.ndarray, theta_plug: float | None = None) -> float:
        """The true wrist force along the task axis n [N] (metrics.json's F_meas); ``theta_plug``: the plug's angle
        of :meth:`X` if already derived this step [rad]."""
        self._theta_plug[0] = self._theta(self._tip_q) if theta_plug is None else theta_plug
        wrist_force_along_rows(self._fw, self._theta_plug, axis[None, :], self._out)
        return float(self._out[0])

    def terms(self, X_c: Any, tracked: str, axis: np.ndarray, F_yd: float, tau: np.ndarray | None,
              dt: float) -> tuple[float, float, float]:  # fmt: skip
        """(tracking, force beyond the floor, torque) of the state just reached (module docstring)."""
        X, Xc = self.X(tracked), np.asarray(X_c, dtype=float).tolist()
        e0, e1 = (Xc[0] - X[0]) / SPEC_ANGLE_RAD, (Xc[1] - X[1]) / SPEC_POSITION_M
        e2, e3 = (Xc[2] - X[2]) / SPEC_POSITION_M, (Xc[3] - X[3]) / SPEC_ANGLE_RAD
        track = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2 + e3 * e3)
        fr = self.plant.fixture_state
        force = 0.0
        if fr is not None:
            speed = (fr.depth_m - self._depth) / dt
            self._depth = fr.depth_m
            if fr.engaged:
                floor = abs(F_yd - fr.target_n) if abs(speed) > SLIDING_SPEED_M_S else 0.0
                F_meas = self.wrist_force_along(axis, X[3] if tracked == "plug_tip" else None)
                force = max(abs(F_yd - F_meas) - floor, 0.0)
        torque = 0.0
        if tau is not None:
            u = np.clip(tau, self._lo, self._hi) / self._hi
            torque = float(u @ u)
        return track, force, torque
