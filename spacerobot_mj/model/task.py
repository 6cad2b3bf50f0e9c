"""The controller's whole model at one state, in one compiled call (Liu & Chen 2023, eq. 3-5, 8-9).

:class:`TaskModel` evaluates X, J_Bt, J_Bt_dot, J_Bt^-1, M_theta, c_theta, M_X and c_X into
preallocated arrays (no allocation per call): what a task-space controller needs each control step.
"""

from __future__ import annotations

import numpy as np

from ._jit import njit
from .dynamics import ReducedModel, reduced_kernel
from .kinematics import jacobian_inverse_kernel, plug_kinematics_kernel, task_space_kernel
from .params import RobotParams

__all__ = ["TaskModel", "task_model_kernel"]


@njit
def task_model_kernel(p: np.ndarray, L: np.ndarray, q: np.ndarray, qd: np.ndarray, X: np.ndarray,
                      X_dot: np.ndarray, J: np.ndarray, J_dot: np.ndarray, J_inv: np.ndarray, M_theta: np.ndarray,
                      c_theta: np.ndarray, M_X: np.ndarray, c_X: np.ndarray) -> float:  # fmt: skip
    """Eq. 4-5, 8 (kinematics), eq. 3 (reduced dynamics) and eq. 9 (task space) at (q, qd).

    Returns det of J_Bt's 3x3 block, 0.0 if singular (then J_inv, M_X, c_X are not written).
    """
    plug_kinematics_kernel(L, q, qd, X, J, J_dot)
    for i in range(4):
        acc = 0.0
        for k in range(4):
            acc += J[i, k] * qd[k]
        X_dot[i] = acc
    reduced_kernel(p, q, qd, M_theta, c_theta)
    det = jacobian_inverse_kernel(J, J_inv)
    if det != 0.0:
        task_space_kernel(M_theta, c_theta, J_inv, J_dot, qd, M_X, c_X)
    return det


class TaskModel:
    """One parameter set's model; :meth:`update` fills the attributes at a state.

    Attributes (after :meth:`update`): X [rad, m, m, rad], X_dot, J (J_Bt), J_dot, J_inv, M_theta
    [kg·m²], c_theta [N·m], M_X [kg, kg·m, kg·m²], c_X [N, N·m]; ``params``: the parameter set.
    """

    def __init__(self, params: RobotParams):
        self.params = params
        self.packed = ReducedModel(params).packed
        self.lengths = np.array(
            [params.links[0].length, params.links[1].length, params.links[2].length + params.tool_length]
        )
        self.X, self.X_dot, self.c_theta, self.c_X = (np.zeros(4) for _ in range(4))
        self.J, self.J_dot, self.J_inv, self.M_theta, self.M_X = (np.zeros((4, 4)) for _ in range(5))

    def update(self, q_theta: np.ndarray, q_theta_dot: np.ndarray) -> TaskModel:
        """Evaluate at q_theta [rad], q_theta_dot [rad/s] (float arrays of 4); raises if J_Bt is singular."""
        det = task_model_kernel(self.packed, self.lengths, q_theta, q_theta_dot, self.X, self.X_dot, self.J,
                                self.J_dot, self.J_inv, self.M_theta, self.c_theta, self.M_X, self.c_X)  # fmt: skip
        if det == 0.0:
            raise np.linalg.LinAlgError("J_Bt is singular (the arm is stretched or folded)")
        return self
