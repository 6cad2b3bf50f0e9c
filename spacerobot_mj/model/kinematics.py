"""Plug kinematics relative to the carrier (Liu & Chen 2023, eq. 4, 5, 8, 9).

X = [theta0, x_Bt, y_Bt, theta_Bt]: carrier attitude, then the tracked point B_t and the plug's
attitude relative to the carrier, origin O1 (eq. 4). theta_Bt = theta1 + theta2 + theta3.
"""

from __future__ import annotations

import math

import numpy as np

from .params import RobotParams

__all__ = [
    "plug_pose",
    "plug_jacobian",
    "plug_jacobian_dot",
    "plug_jacobian_inverse",
    "plug_kinematics",
    "task_space",
    "task_space_coriolis",
]


_ZERO4 = (0.0, 0.0, 0.0, 0.0)


def _lengths(params: RobotParams) -> tuple[float, float, float]:
    return params.links[0].length, params.links[1].length, params.links[2].length + params.tool_length


def plug_pose(params: RobotParams, q_theta: np.ndarray) -> np.ndarray:
    """X of Liu & Chen 2023, eq. 4: [theta0 [rad], x_Bt [m], y_Bt [m], theta_Bt [rad]]."""
    return plug_kinematics(params, q_theta, _ZERO4)[0]


def plug_jacobian(params: RobotParams, q_theta: np.ndarray) -> np.ndarray:
    """Augmented Jacobian J_Bt of Liu & Chen 2023, eq. 5: X_dot = J_Bt q_theta_dot (4x4)."""
    return plug_kinematics(params, q_theta, _ZERO4)[1]


def plug_jacobian_dot(params: RobotParams, q_theta: np.ndarray, q_theta_dot: np.ndarray) -> np.ndarray:
    """Time derivative of J_Bt (Liu & Chen 2023, eq. 8) (4x4)."""
    return plug_kinematics(params, q_theta, q_theta_dot)[2]


def task_space(M_theta: np.ndarray, c_theta: np.ndarray, J: np.ndarray, J_dot: np.ndarray, q_theta_dot: np.ndarray):
    """M_X and the task-space bias c_X of Liu & Chen 2023, eq. 9.

    M_X = J^-T M_theta J^-1 and c_X = H_X X_dot = J^-T c_theta - M_X J_dot q_theta_dot, which is the
    paper's H_X = J^-T (H_theta - M_theta J^-1 J_dot) J^-1 applied to X_dot.
    Returns (M_X, c_X).
    """
    J_inv = plug_jacobian_inverse(J)
    M_X = J_inv.T @ M_theta @ J_inv
    c_X = J_inv.T @ c_theta - M_X @ (J_dot @ q_theta_dot)
    return M_X, c_X


def plug_kinematics(params: RobotParams, q_theta, q_theta_dot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X, J_Bt, J_Bt_dot) of Liu & Chen 2023, eq. 4, 5, 8 in one pass (shared sines and cosines).

    Eq. 4: x_Bt = L1 sin t1 + L2 sin(t1 + t2) + (L3 + Lt) sin theta_Bt, y_Bt likewise with cos.
    """
    L1, L2, L3t = _lengths(params)
    t0, t1, t2, t3 = (float(v) for v in q_theta)
    _, w1, w2, w3 = (float(v) for v in q_theta_dot)
    a2 = t1 + t2
    a3 = a2 + t3
    s1, s2, s3 = L1 * math.sin(t1), L2 * math.sin(a2), L3t * math.sin(a3)
    c1, c2, c3 = L1 * math.cos(t1), L2 * math.cos(a2), L3t * math.cos(a3)
    w12, w123 = w1 + w2, w1 + w2 + w3
    X = np.array([t0, s1 + s2 + s3, c1 + c2 + c3, a3])
    J = np.array(
        [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, c1 + c2 + c3, c2 + c3, c3],
            [0.0, -(s1 + s2 + s3), -(s2 + s3), -s3],
            [0.0, 1.0, 1.0, 1.0],
        ]
    )
    ds1, ds2, ds3 = s1 * w1, s2 * w12, s3 * w123
    dc1, dc2, dc3 = c1 * w1, c2 * w12, c3 * w123
    J_dot = np.array(
        [
            [0.0, 0.0, 0.0, 0.0],
            [0.0, -(ds1 + ds2 + ds3), -(ds2 + ds3), -ds3],
            [0.0, -(dc1 + dc2 + dc3), -(dc2 + dc3), -dc3],
            [0.0, 0.0, 0.0, 0.0],
        ]
    )
    return X, J, J_dot


def plug_jacobian_inverse(J: np.ndarray) -> np.ndarray:
    """J_Bt^-1 in closed form: row 0 is e0, the rest the adjugate of the 3x3 block (eq. 8)."""
    a, b, c = J[1, 1], J[1, 2], J[1, 3]
    d, e, f = J[2, 1], J[2, 2], J[2, 3]
    # block B = [[a, b, c], [d, e, f], [1, 1, 1]]
    A00, A01, A02 = e - f, c - b, b * f - c * e
    A10, A11, A12 = f - d, a - c, c * d - a * f
    A20, A21, A22 = d - e, b - a, a * e - b * d
    det = a * A00 + b * A10 + c * A20
    if abs(det) < 1e-12:
        raise np.linalg.LinAlgError("J_Bt is singular (the arm is stretched or folded)")
    r = 1.0 / det
    return np.array(
        [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, A00 * r, A01 * r, A02 * r],
            [0.0, A10 * r, A11 * r, A12 * r],
            [0.0, A20 * r, A21 * r, A22 * r],
        ]
    )


def task_space_coriolis(M_theta_dot: np.ndarray, H_theta: np.ndarray, M_theta: np.ndarray, J: np.ndarray,
                        J_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(M_X_dot, H_X) of Liu & Chen 2023, eq. 9: H_X = J^-T (H_theta - M_theta J^-1 J_dot) J^-1, and
    M_X_dot = d/dt (J^-T M_theta J^-1) from M_theta_dot; Property 1 says M_X_dot - 2 H_X is skew."""
    Ji = plug_jacobian_inverse(J)
    Ji_dot = -Ji @ J_dot @ Ji
    H_X = Ji.T @ (H_theta - M_theta @ Ji @ J_dot) @ Ji
    M_X_dot = Ji_dot.T @ M_theta @ Ji + Ji.T @ M_theta_dot @ Ji + Ji.T @ M_theta @ Ji_dot
    return M_X_dot, H_X
