"""Plug kinematics relative to the carrier (Liu & Chen 2023, eq. 4, 5, 8, 9).

X = [theta0, x_Bt, y_Bt, theta_Bt]: carrier attitude, then the tracked point B_t and the plug's
attitude relative to the carrier, origin O1 (eq. 4). theta_Bt = theta1 + theta2 + theta3.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .params import RobotParams

__all__ = [
    "plug_pose",
    "row_norms_kernel",
    "plug_jacobian",
    "plug_jacobian_dot",
    "plug_jacobian_inverse",
    "plug_kinematics",
    "task_space_coriolis",
    "plug_kinematics_kernel",
    "jacobian_inverse_kernel",
    "task_space_kernel",
    "plug_motion_rows",
    "chain_lengths",
    "mul_acc_kernel",
    "mul_kernel",
    "mul_t_kernel",
    "SINGULAR",
]


_ZERO4 = (0.0, 0.0, 0.0, 0.0)
#: The message of every error raised for a singular J_Bt.
SINGULAR = "J_Bt is singular (the arm is stretched or folded)"


def chain_lengths(params: RobotParams) -> np.ndarray:
    """(L1, L2, L3 + Lt) [m]: the lengths of eq. 4, in the kernels' layout."""
    return np.array([params.links[0].length, params.links[1].length, params.links[2].length + params.tool_length])


def plug_pose(params: RobotParams, q_theta: np.ndarray) -> np.ndarray:
    """X of Liu & Chen 2023, eq. 4: [theta0 [rad], x_Bt [m], y_Bt [m], theta_Bt [rad]]."""
    return plug_kinematics(params, q_theta, _ZERO4)[0]


def plug_jacobian(params: RobotParams, q_theta: np.ndarray) -> np.ndarray:
    """Augmented Jacobian J_Bt of Liu & Chen 2023, eq. 5: X_dot = J_Bt q_theta_dot (4x4)."""
    return plug_kinematics(params, q_theta, _ZERO4)[1]


def plug_jacobian_dot(params: RobotParams, q_theta: np.ndarray, q_theta_dot: np.ndarray) -> np.ndarray:
    """Time derivative of J_Bt (Liu & Chen 2023, eq. 8) (4x4)."""
    return plug_kinematics(params, q_theta, q_theta_dot)[2]


def plug_kinematics(params: RobotParams, q_theta, q_theta_dot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X, J_Bt, J_Bt_dot) of Liu & Chen 2023, eq. 4, 5, 8 in one pass (:func:`plug_kinematics_kernel`)."""
    X, J, J_dot = np.empty(4), np.empty((4, 4)), np.empty((4, 4))
    L = chain_lengths(params)
    plug_kinematics_kernel(L, np.asarray(q_theta, dtype=float), np.asarray(q_theta_dot, dtype=float), X, J, J_dot)
    return X, J, J_dot


def plug_jacobian_inverse(J: np.ndarray) -> np.ndarray:
    """J_Bt^-1 in closed form (:func:`jacobian_inverse_kernel`); raises if J_Bt is singular."""
    J_inv = np.empty((4, 4))
    if jacobian_inverse_kernel(np.asarray(J, dtype=float), J_inv) == 0.0:
        raise np.linalg.LinAlgError(SINGULAR)
    return J_inv


@njit
def plug_kinematics_kernel(L: np.ndarray, q: np.ndarray, qd: np.ndarray, X: np.ndarray, J: np.ndarray,
                           J_dot: np.ndarray) -> None:  # fmt: skip
    """X, J_Bt, J_Bt_dot (Liu & Chen 2023, eq. 4, 5, 8) into the given arrays; L = (L1, L2, L3 + Lt).

    Eq. 4: x_Bt = L1 sin t1 + L2 sin(t1 + t2) + (L3 + Lt) sin theta_Bt, y_Bt likewise with cos,
    theta_Bt = t1 + t2 + t3; J_Bt = dX/dq_theta (eq. 5), J_Bt_dot its time derivative.
    """
    t1, t2, t3 = q[1], q[2], q[3]
    w1, w2, w3 = qd[1], qd[2], qd[3]
    a2 = t1 + t2
    a3 = a2 + t3
    s1, s2, s3 = L[0] * math.sin(t1), L[1] * math.sin(a2), L[2] * math.sin(a3)
    c1, c2, c3 = L[0] * math.cos(t1), L[1] * math.cos(a2), L[2] * math.cos(a3)
    w12, w123 = w1 + w2, w1 + w2 + w3
    X[0], X[1], X[2], X[3] = q[0], s1 + s2 + s3, c1 + c2 + c3, a3
    J[:] = 0.0
    J[0, 0] = 1.0
    J[1, 1], J[1, 2], J[1, 3] = c1 + c2 + c3, c2 + c3, c3
    J[2, 1], J[2, 2], J[2, 3] = -(s1 + s2 + s3), -(s2 + s3), -s3
    J[3, 1] = J[3, 2] = J[3, 3] = 1.0
    ds1, ds2, ds3 = s1 * w1, s2 * w12, s3 * w123
    dc1, dc2, dc3 = c1 * w1, c2 * w12, c3 * w123
    J_dot[:] = 0.0
    J_dot[1, 1], J_dot[1, 2], J_dot[1, 3] = -(ds1 + ds2 + ds3), -(ds2 + ds3), -ds3
    J_dot[2, 1], J_dot[2, 2], J_dot[2, 3] = -(dc1 + dc2 + dc3), -(dc2 + dc3), -dc3


@njit
def jacobian_inverse_kernel(J: np.ndarray, J_inv: np.ndarray) -> float:
    """J_Bt^-1 into ``J_inv``: row 0 is e0, the rest the adjugate of the 3x3 block (Liu & Chen 2023, eq. 8).

    Returns det of the block, or 0.0 (``J_inv`` untouched) if J_Bt is singular (|det| < 1e-12).
    """
    a, b, c = J[1, 1], J[1, 2], J[1, 3]
    d, e, f = J[2, 1], J[2, 2], J[2, 3]
    # block B = [[a, b, c], [d, e, f], [1, 1, 1]]
    A00, A01, A02 = e - f, c - b, b * f - c * e
    A10, A11, A12 = f - d, a - c, c * d - a * f
    A20, A21, A22 = d - e, b - a, a * e - b * d
    det = a * A00 + b * A10 + c * A20
    if abs(det) < 1e-12:
        return 0.0
    r = 1.0 / det
    J_inv[:] = 0.0
    J_inv[0, 0] = 1.0
    J_inv[1, 1], J_inv[1, 2], J_inv[1, 3] = A00 * r, A01 * r, A02 * r
    J_inv[2, 1], J_inv[2, 2], J_inv[2, 3] = A10 * r, A11 * r, A12 * r
    J_inv[3, 1], J_inv[3, 2], J_inv[3, 3] = A20 * r, A21 * r, A22 * r
    return det


@njit
def task_space_kernel(M_theta: np.ndarray, c_theta: np.ndarray, J_inv: np.ndarray, J_dot: np.ndarray,
                      q_theta_dot: np.ndarray, M_X: np.ndarray, c_X: np.ndarray) -> None:  # fmt: skip
    """M_X = J^-T M_theta J^-1 and c_X = J^-T c_theta - M_X J_dot q_theta_dot (Liu & Chen 2023, eq. 9)."""
    T = np.zeros((4, 4))  # M_theta J^-1
    for i in range(4):
        for j in range(4):
            acc = 0.0
            for k in range(4):
                acc += M_theta[i, k] * J_inv[k, j]
            T[i, j] = acc
    for i in range(4):
        for j in range(i, 4):
            acc = 0.0
            for k in range(4):
                acc += J_inv[k, i] * T[k, j]
            M_X[i, j] = acc
            M_X[j, i] = acc
    v = np.empty(4)  # J_dot q_theta_dot
    for i in range(4):
        acc = 0.0
        for k in range(4):
            acc += J_dot[i, k] * q_theta_dot[k]
        v[i] = acc
    for i in range(4):
        acc = 0.0
        for k in range(4):
            acc += J_inv[k, i] * c_theta[k] - M_X[i, k] * v[k]
        c_X[i] = acc


@njit
def mul_acc_kernel(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out += A x (4x4 times 4), each out_i accumulated term by term over k in order (the kernels' one
    matrix-vector product: the order fixes the rounding)."""
    for i in range(4):
        acc = out[i]
        for k in range(4):
            acc += A[i, k] * x[k]
        out[i] = acc


@njit
def mul_kernel(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = A x (4x4 times 4), by :func:`mul_acc_kernel` from 0."""
    out[:] = 0.0
    mul_acc_kernel(A, x, out)


@njit
def mul_t_kernel(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:
    """out = A^T x (4x4 transposed times 4), summed in order from 0.0: e.g. tau_theta = J_Bt^T tau_X."""
    for j in range(4):
        acc = 0.0
        for i in range(4):
            acc += A[i, j] * x[i]
        out[j] = acc


@njit
def plug_motion_rows(L: np.ndarray, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, X: np.ndarray,
                     X_dot: np.ndarray, X_ddot: np.ndarray) -> None:  # fmt: skip
    """Row by row: X (Liu & Chen 2023, eq. 4), X_dot = J_Bt qd (eq. 5), X_ddot = J_Bt qdd + J_Bt_dot qd (eq. 8).

    L: (n, 3) lengths (L1, L2, L3 + Lt) per row; q, qd, qdd: (n, 4) joint states.
    """
    J = np.empty((4, 4))
    J_dot = np.empty((4, 4))
    for r in range(q.shape[0]):
        plug_kinematics_kernel(L[r], q[r], qd[r], X[r], J, J_dot)
        for i in range(4):
            v = 0.0
            a = 0.0
            for k in range(4):
                v += J[i, k] * qd[r, k]
                a += J[i, k] * qdd[r, k] + J_dot[i, k] * qd[r, k]
            X_dot[r, i] = v
            X_ddot[r, i] = a


def task_space_coriolis(M_theta_dot: np.ndarray, H_theta: np.ndarray, M_theta: np.ndarray, J: np.ndarray,
                        J_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(M_X_dot, H_X) of Liu & Chen 2023, eq. 9: H_X = J^-T (H_theta - M_theta J^-1 J_dot) J^-1, and
    M_X_dot = d/dt (J^-T M_theta J^-1) from M_theta_dot; Property 1 says M_X_dot - 2 H_X is skew."""
    Ji = plug_jacobian_inverse(J)
    Ji_dot = -Ji @ J_dot @ Ji
    H_X = Ji.T @ (H_theta - M_theta @ Ji @ J_dot) @ Ji
    M_X_dot = Ji_dot.T @ M_theta @ Ji + Ji.T @ M_theta_dot @ Ji + Ji.T @ M_theta @ Ji_dot
    return M_X_dot, H_X


@njit
def row_norms_kernel(W: np.ndarray, out: np.ndarray) -> None:
    """out_i = ||W_i|| (the norm of each channel's weights, logged as W_norm) [-]."""
    for i in range(W.shape[0]):
        acc = 0.0
        for j in range(W.shape[1]):
            acc += W[i, j] * W[i, j]
        out[i] = math.sqrt(acc)
