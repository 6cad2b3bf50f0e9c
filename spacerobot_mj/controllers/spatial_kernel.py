"""The spatial default's law after its model update, compiled: one kernel per control step.

:func:`spatial_impedance_kernel` is :meth:`~spacerobot_mj.controllers.spatial.SpatialImpedance.compute`'s numpy
path (law "model", no network; its reference, kept beside it and run with ``compiled=False``) written out as
scalar loops: the wrist wrench in the carrier frame, the admittance along n (Liu & Chen 2023, eq. 6-7, the
planar :func:`~spacerobot_mj.model.impedance.admittance_step`), the errors on SO(3) (:func:`log3`, the inverse
of Rodrigues' formula), the computed torque tau = M_theta J_Bt^-1 (a - J_Bt_dot v_theta) + c_theta (eq. 2-3 and
9) and the wrist feedforward J_Bt^T W (eq. 28, measured-force reading). The same operations in the same order up
to the small products' summation order and the 6x6 solve (Gaussian elimination with partial pivoting, as LAPACK's
``dgesv``): the two agree to round-off (tests/test_spatial_controllers.py). About 30 numpy calls of ~2 µs each
become one call.
"""

from __future__ import annotations

import math

import numpy as np

from ..model._jit import njit
from ..model.impedance import admittance_step
from .base import STUCK_FORCE_N, STUCK_SPEED_M_S

__all__ = ["log3", "solve_kernel", "spatial_impedance_kernel"]


@njit
def log3(R: np.ndarray, out: np.ndarray) -> None:
    """log of a rotation matrix R (3x3) as a rotation vector [rad] into ``out`` (3) (as
    :func:`~spacerobot_mj.sim.spatial_recorder.rotation_log`: accurate near the identity and below pi - 1e-6)."""
    w0, w1, w2 = R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]
    c = min(max((R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0, -1.0), 1.0)
    s = 0.5 * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    angle = math.atan2(s, c)
    k = 0.5 if angle < 1e-6 else angle / (2.0 * s)
    out[0], out[1], out[2] = k * w0, k * w1, k * w2


@njit
def solve_kernel(A: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """x = A^-1 b for a small square A (Gaussian elimination with partial pivoting; A and b are not changed)."""
    n = b.shape[0]
    U = A.copy()
    y = b.copy()
    for j in range(n):
        p = j
        for i in range(j + 1, n):
            if abs(U[i, j]) > abs(U[p, j]):
                p = i
        if p != j:
            for k in range(n):
                U[j, k], U[p, k] = U[p, k], U[j, k]
            y[j], y[p] = y[p], y[j]
        for i in range(j + 1, n):
            f = U[i, j] / U[j, j]
            for k in range(j, n):
                U[i, k] -= f * U[j, k]
            y[i] -= f * y[j]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for k in range(i + 1, n):
            acc -= U[i, k] * x[k]
        x[i] = acc / U[i, i]


@njit
def _mv(A: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * v[j]
        out[i] = acc


@njit
def spatial_impedance_kernel(M_theta, c_theta, J, dJ_qd, R0, R, p, omega0, qd, force, torque, wrist_offset,
                             R0_d, omega0_d, alpha0_d, p_d, v_d, a_d, R_d, w_d, dw_d, n, F_yd, mode, gains, x, dt,
                             K_P, K_D, feedforward, tau, e):  # fmt: skip
    """One step of the law (module docstring). Inputs as ``SpatialImpedance.compute`` has them: the believed
    model's M_theta (9x9), c_theta (9), J_rel (6x6), dJ_rel theta_dot (6), R0 (world), R and p (the tracked frame
    in the carrier frame, p from O1) [m]; the sensed body rates omega0 [rad/s], joint rates qd [rad/s], wrist force
    [N] and torque [N·m]; ``wrist_offset`` the wrist point from the tracked point in the tracked frame [m]; the
    reference (``SpatialReference``'s arrays, F_yd [N]); ``mode`` 0 off, 1 virtual, 2 measured; ``gains`` (5)
    M_Bt, B_Bt, K_Bt, k_i, leak; ``x`` (4) the admittance state (stepped in place), ``dt`` [s]; the PD's K_P
    [1/s²], K_D [1/s]; ``feedforward`` the wrist feedforward. Writes ``tau`` (9) [N·m] and ``e`` (9) (attitude,
    position, orientation errors); returns (s [m], F_meas [N])."""
    twist = np.empty(6)
    _mv(J, qd, twist)
    r = np.empty(3)
    _mv(R, wrist_offset, r)
    f = np.empty(3)
    _mv(R, force, f)
    mt = np.empty(3)
    _mv(R, torque, mt)
    mt[0] += r[1] * f[2] - r[2] * f[1]
    mt[1] += r[2] * f[0] - r[0] * f[2]
    mt[2] += r[0] * f[1] - r[1] * f[0]
    F_meas = n[0] * f[0] + n[1] * f[1] + n[2] * f[2]
    speed = n[0] * twist[0] + n[1] * twist[1] + n[2] * twist[2]
    s0 = s1 = s2 = 0.0
    if mode != 0:
        e_F = F_yd - (F_meas if mode == 2 else 0.0)
        stuck = abs(F_meas) > STUCK_FORCE_N and abs(speed) < STUCK_SPEED_M_S
        admittance_step(x, dt, gains[0], gains[1], gains[2], gains[3], gains[4], e_F, stuck)
        s0, s1, s2 = x[0], x[1], x[2]
    # errors: attitude log(R0_d^T R0) (body), position p - p_c, orientation log(R R_d^T) (carrier frame)
    A = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            A[i, j] = R0_d[0, i] * R0[0, j] + R0_d[1, i] * R0[1, j] + R0_d[2, i] * R0[2, j]
    log3(A, e[0:3])
    for i in range(3):
        for j in range(3):
            A[i, j] = R[i, 0] * R_d[j, 0] + R[i, 1] * R_d[j, 1] + R[i, 2] * R_d[j, 2]
    log3(A, e[6:9])
    B = np.empty((3, 3))  # R0^T R0_d
    for i in range(3):
        for j in range(3):
            B[i, j] = R0[0, i] * R0_d[0, j] + R0[1, i] * R0_d[1, j] + R0[2, i] * R0_d[2, j]
    om = np.empty(3)
    _mv(B, omega0_d, om)
    al = np.empty(3)
    _mv(B, alpha0_d, al)
    a = np.empty(9)
    for i in range(3):
        e[3 + i] = p[i] - (p_d[i] + n[i] * s0)
        a[i] = al[i] - K_D * (omega0[i] - om[i]) - K_P * e[i]
        a[3 + i] = (a_d[i] + n[i] * s2) - K_D * (twist[i] - (v_d[i] + n[i] * s1)) - K_P * e[3 + i]
        a[6 + i] = dw_d[i] - K_D * (twist[3 + i] - w_d[i]) - K_P * e[6 + i]
    v_dot = np.empty(9)
    v_dot[0:3] = a[0:3]
    rhs = np.empty(6)
    for i in range(6):
        rhs[i] = a[3 + i] - dJ_qd[i]
    sol = np.empty(6)
    solve_kernel(J, rhs, sol)
    v_dot[3:9] = sol
    _mv(M_theta, v_dot, tau)
    for i in range(9):
        tau[i] += c_theta[i]
    if feedforward:
        W = np.empty(6)
        W[0:3] = f
        W[3:6] = mt
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += J[j, i] * W[j]
            tau[3 + i] += acc
    return s0, F_meas
