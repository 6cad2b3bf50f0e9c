"""The impedance law of Liu & Chen 2023, eq. 6-7, read as an admittance along the task axis n, discretised once:
the bundled controllers' outer loop (:mod:`spacerobot_mj.controllers.base`) and the testbed's own compliant
reference (:mod:`spacerobot_mj.core.compliance`) both step it.

    M_Bt s_ddot + B_Bt s_dot + K_Bt s = e_F,   e_F = F_yd - F_ref (+ F_i),   X_c = X_d + n s          (eq. 6, 7)

F_ref is 0 (the paper's "virtual" reading) or the measured force along n ("measured"). The step is implicit in
the stiffness and damping terms (unconditionally stable at any dt). F_i is a project extension
(docs/controllers.md): with k_i > 0, while the plug is stuck it integrates the force error (F_i += dt k_i e_F),
so the static output force converges to F_yd whatever the stuck offset; while sliding it decays at ``leak``.
The state is x = [s [m], s_dot [m/s], s_ddot [m/s²], F_i [N]].
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import njit
from .kinematics import mul_kernel, plug_kinematics_kernel

__all__ = ["admittance_rows", "admittance_rows_reference", "admittance_step", "sensed_inputs_rows"]


@njit
def admittance_step(x: np.ndarray, dt: float, M: float, B: float, K: float, k_i: float, leak: float, e_F: float,
                    stuck: bool) -> None:  # fmt: skip
    """One step of the law (module docstring) on the state ``x`` (4,), in place; gains [kg, N·s/m, N/m, 1/s, 1/s],
    ``dt`` [s], ``e_F`` [N]."""
    if k_i > 0.0:
        if stuck:
            x[3] += dt * k_i * e_F
        else:
            x[3] -= dt * leak * x[3]
        e_F = e_F + x[3]
    # Liu & Chen 2023, eq. 6 with s_ddot = (s_new - s - dt s_dot) / dt², s_dot_new = (s_new - s) / dt:
    s_new = (e_F + M / dt**2 * (x[0] + dt * x[1]) + B / dt * x[0]) / (M / dt**2 + B / dt + K)
    s_dot_new = (s_new - x[0]) / dt
    x[2] = (s_dot_new - x[1]) / dt
    x[0] = s_new
    x[1] = s_dot_new


@njit
def admittance_rows(x: np.ndarray, dt: float, gains: np.ndarray, e_F: np.ndarray, stuck: np.ndarray,
                    active: np.ndarray, restart: np.ndarray, s: np.ndarray) -> None:  # fmt: skip
    """The law over rows: ``gains`` (n, 5) = M_Bt, B_Bt, K_Bt, k_i, leak per row; the state ``x`` (4,) carried
    across calls; a row of ``restart`` zeroes it first (the impedance mode changed); an ``active`` row steps it and
    gives its s [m], an inactive one (impedance off) leaves it and gives 0. Writes ``s`` (n,)."""
    for r in range(e_F.shape[0]):
        if restart[r]:
            x[:] = 0.0
        if active[r]:
            g = gains[r]
            admittance_step(x, dt, g[0], g[1], g[2], g[3], g[4], e_F[r], stuck[r])
            s[r] = x[0]
        else:
            s[r] = 0.0


def admittance_rows_reference(x: np.ndarray, dt: float, gains: np.ndarray, e_F: np.ndarray, stuck: np.ndarray,
                              active: np.ndarray, restart: np.ndarray, s: np.ndarray) -> None:  # fmt: skip
    """:func:`admittance_rows` in plain Python (the numpy reference its test compares the kernel with)."""
    for r in range(len(e_F)):
        if restart[r]:
            x[:] = 0.0
        if not active[r]:
            s[r] = 0.0
            continue
        M, B, K, k_i, leak = (float(v) for v in gains[r])
        ef = float(e_F[r])
        if k_i > 0.0:
            x[3] = x[3] + dt * k_i * ef if stuck[r] else x[3] - dt * leak * x[3]
            ef = ef + x[3]
        s_new = (ef + M / dt**2 * (x[0] + dt * x[1]) + B / dt * x[0]) / (M / dt**2 + B / dt + K)
        s_dot_new = (s_new - x[0]) / dt
        x[2] = (s_dot_new - x[1]) / dt
        x[0], x[1] = s_new, s_dot_new
        s[r] = x[0]


@njit
def sensed_inputs_rows(L: np.ndarray, q: np.ndarray, qd: np.ndarray, fw: np.ndarray, n: np.ndarray,
                       F_along: np.ndarray, speed: np.ndarray) -> None:  # fmt: skip
    """Row by row, what the law is driven by, as the robot senses it: the wrist force (fx, fy) [N] in the carrier
    frame along n (rotated by theta_Bt of the sensed joint angles, Liu & Chen 2023, eq. 4) and the tracked
    point's speed along n, n . J_Bt(q) qd [m/s] (eq. 5), with the lengths ``L`` (n, 3) of the robot's model.
    The same operations, in the same order, as the controllers' kernels (spacerobot_mj.controllers.base)."""
    X = np.empty(4)
    X_dot = np.empty(4)
    J = np.empty((4, 4))
    J_dot = np.empty((4, 4))
    for r in range(q.shape[0]):
        plug_kinematics_kernel(L[r], q[r], qd[r], X, J, J_dot)
        mul_kernel(J, qd[r], X_dot)
        c, s_ = math.cos(X[3]), math.sin(X[3])
        fx, fy = fw[r, 0], fw[r, 1]
        F_along[r] = (c * fx + s_ * fy) * n[r, 1] + (-s_ * fx + c * fy) * n[r, 2]
        nr = n[r]
        speed[r] = nr[0] * X_dot[0] + nr[1] * X_dot[1] + nr[2] * X_dot[2] + nr[3] * X_dot[3]
