"""The spatial robot's controller protocol: what the run loop gives a controller and what it takes back.

As for the planar robot (:mod:`spacerobot_mj.controllers.interface`), a controller is any object with
``compute(obs, ref) -> tau``; ``reset(belief, dt)`` and ``state()`` are used when present. Here ``tau`` is nine
torques [N·m]: the carrier's attitude torques about its body x, y, z (tau0_x, tau0_y, tau0_z), then the six arm
joints in chain order (shoulder yaw, shoulder pitch, elbow pitch, wrist roll, wrist pitch, wrist twist), and
``belief`` is a :class:`~spacerobot_mj.model.spatial_params.SpatialRobotParams`. A controller sees only what a
real robot senses (:class:`SpatialObservation`: attitude, body rates, joint encoders, the wrist force/torque
sensor) and what the mission asks (:class:`SpatialReference`); never MuJoCo, contacts, the carrier's position or
velocity, or the true parameters. numpy only.

The task (docs/controllers.md, "The spatial robot"): the carrier's attitude R0 in the world, and the tracked
point's position p from O1 and its orientation R, both in the carrier frame. The scenario's planar rows
[theta0, x, y, theta_t] are lifted by :func:`lift_rows`: R0_d = Rz(-theta0), p_d = (x, y, 0), R_d = Rz(-theta_t)
(clockwise-positive angles, as Liu & Chen 2023, eq. 4 reads them, are turns about -z).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["N_TORQUES", "SpatialObservation", "SpatialReference", "lift_rows", "rot_z"]

N_TORQUES = 9  # attitude (3), arm (6)


@dataclass
class SpatialObservation:
    """What the spatial robot senses at one control step (valid during ``compute``; copy what you keep).

    Attributes:
        t: time since the start of the run [s].
        carrier_quat: the carrier's attitude in the world, quaternion (w, x, y, z) [-] (a star tracker).
        carrier_rate: its angular velocity in the carrier (body) frame [rad/s] (a gyro).
        q_arm: the six joint angles [rad] (encoders), chain order.
        qd_arm: their rates [rad/s].
        wrist_force: force the gripper exerts on the plug, in the wrist frame (the hand's axes; +y along the plug
            toward its tip) [N].
        wrist_torque: torque the gripper exerts on the plug about the wrist point, same frame [N·m].
    """

    t: float
    carrier_quat: np.ndarray
    carrier_rate: np.ndarray
    q_arm: np.ndarray
    qd_arm: np.ndarray
    wrist_force: np.ndarray
    wrist_torque: np.ndarray


@dataclass
class SpatialReference:
    """What the scenario asks at one control step (valid during ``compute``; read-only arrays).

    Attributes:
        R0_d: desired carrier attitude in the world (3x3) [-]; omega0_d, alpha0_d: its angular velocity and
            acceleration in the carrier frame [rad/s, rad/s²].
        p_d, v_d, a_d: desired position of the tracked point from O1 in the carrier frame and its rates
            [m, m/s, m/s²].
        R_d: desired orientation of the tracked frame in the carrier frame (3x3); w_d, dw_d: its angular velocity
            and acceleration in the carrier frame [rad/s, rad/s²].
        F_yd: desired output force along the task axis [N] (Liu & Chen 2023, sec. 5).
        axis: n, the unit task direction in the carrier frame (3) (e.g. (0, -1, 0): into the hole).
        impedance: "off", "virtual" or "measured" (as the planar Reference).
        holding: the gripper holds the plug (a model should include it).
        tracked: "plug_tip" (B_t) or "gripper".
        stage_index, stage: the scenario stage.
        X_d: the scenario's planar row [theta0, x, y, theta_t] this reference was lifted from.
    """

    R0_d: np.ndarray = field(default_factory=lambda: np.eye(3))
    omega0_d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    alpha0_d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    p_d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    v_d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    a_d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    R_d: np.ndarray = field(default_factory=lambda: np.eye(3))
    w_d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    dw_d: np.ndarray = field(default_factory=lambda: np.zeros(3))
    F_yd: float = 0.0
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, -1.0, 0.0]))
    impedance: str = "off"
    holding: bool = True
    tracked: str = "plug_tip"
    stage_index: int = 0
    stage: str = ""
    X_d: np.ndarray = field(default_factory=lambda: np.zeros(4))


def rot_z(angle: np.ndarray) -> np.ndarray:
    """Rotations about +z by ``angle`` [rad] (any shape), as (..., 3, 3)."""
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((*a.shape, 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def lift_rows(X: np.ndarray, X_dot: np.ndarray, X_ddot: np.ndarray) -> dict[str, np.ndarray]:
    """The planar rows [theta0, x, y, theta_t] (n, 4) and their rates as the spatial task (module docstring):
    ``R0_d`` (n, 3, 3), ``omega0_d``, ``alpha0_d`` (n, 3), ``p_d``, ``v_d``, ``a_d`` (n, 3), ``R_d`` (n, 3, 3),
    ``w_d``, ``dw_d`` (n, 3). A clockwise angle phi is a turn by -phi about z."""
    X, X_dot, X_ddot = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (X, X_dot, X_ddot))
    n = X.shape[0]

    def vec(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
        return np.column_stack([a, b, c])

    z = np.zeros(n)
    return {
        "R0_d": rot_z(-X[:, 0]),
        "omega0_d": vec(z, z, -X_dot[:, 0]),
        "alpha0_d": vec(z, z, -X_ddot[:, 0]),
        "p_d": vec(X[:, 1], X[:, 2], z),
        "v_d": vec(X_dot[:, 1], X_dot[:, 2], z),
        "a_d": vec(X_ddot[:, 1], X_ddot[:, 2], z),
        "R_d": rot_z(-X[:, 3]),
        "w_d": vec(z, z, -X_dot[:, 3]),
        "dw_d": vec(z, z, -X_ddot[:, 3]),
    }
