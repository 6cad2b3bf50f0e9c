"""The controller's whole model at one state, in one compiled call (Liu & Chen 2023, eq. 3-5, 8-9).

:class:`TaskModel` evaluates X, J_Bt, J_Bt_dot, J_Bt^-1, M_theta, c_theta, M_X and c_X into
preallocated arrays (no allocation per call): what a task-space controller needs each control step.
"""

from __future__ import annotations

import numpy as np

from ._jit import njit
from .dynamics import ReducedModel, payload_geometry, reduced_kernel
from .kinematics import chain_lengths, jacobian_inverse_kernel, plug_kinematics_kernel, task_space_kernel
from .params import RobotParams

__all__ = ["BUF_SIZE", "LAYOUT", "SINGULAR", "TaskModel", "task_model_kernel"]


#: Layout of :attr:`TaskModel.buf`: name -> (offset, shape).
LAYOUT = {
    "X": (0, (4,)), "X_dot": (4, (4,)), "c_theta": (8, (4,)), "c_X": (12, (4,)), "J": (16, (4, 4)),
    "J_dot": (32, (4, 4)), "J_inv": (48, (4, 4)), "M_theta": (64, (4, 4)), "M_X": (80, (4, 4)),
}  # fmt: skip
BUF_SIZE = 96


@njit
def task_model_kernel(p: np.ndarray, L: np.ndarray, q: np.ndarray, qd: np.ndarray, buf: np.ndarray) -> float:
    """Liu & Chen 2023, eq. 4-5, 8 (kinematics), eq. 3 (reduced dynamics), eq. 9 (task space) at (q, qd) into ``buf``
    (:data:`LAYOUT`). Returns det of J_Bt's 3x3 block, 0.0 if singular (then J_inv, M_X, c_X are not written).
    """
    X, X_dot, c_theta, c_X = buf[0:4], buf[4:8], buf[8:12], buf[12:16]
    J, J_dot, J_inv = buf[16:32].reshape(4, 4), buf[32:48].reshape(4, 4), buf[48:64].reshape(4, 4)
    M_theta, M_X = buf[64:80].reshape(4, 4), buf[80:96].reshape(4, 4)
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

    Attributes (after :meth:`update`; views of one buffer ``buf``, see :data:`LAYOUT`): X [rad, m, m, rad],
    X_dot, J (J_Bt), J_dot, J_inv, M_theta [kg·m²], c_theta [N·m], M_X [kg, kg·m, kg·m²], c_X [N, N·m];
    ``params``: the parameter set; ``packed``, ``lengths``: it in the kernels' layout.
    """

    X: np.ndarray
    X_dot: np.ndarray
    c_theta: np.ndarray
    c_X: np.ndarray
    J: np.ndarray
    J_dot: np.ndarray
    J_inv: np.ndarray
    M_theta: np.ndarray
    M_X: np.ndarray

    def __init__(self, params: RobotParams):
        self.params = params
        self.packed = ReducedModel(params).packed
        self.lengths = chain_lengths(params)
        #: the held payload's place (payload_geometry), or None
        self.payload = payload_geometry(params) if params.payload is not None else None
        self.buf = np.zeros(BUF_SIZE)
        for name, (off, shape) in LAYOUT.items():
            setattr(self, name, self.buf[off : off + int(np.prod(shape))].reshape(shape))

    def update(self, q_theta: np.ndarray, q_theta_dot: np.ndarray) -> TaskModel:
        """Evaluate at q_theta [rad], q_theta_dot [rad/s] (float arrays of 4); raises if J_Bt is singular."""
        if task_model_kernel(self.packed, self.lengths, q_theta, q_theta_dot, self.buf) == 0.0:
            raise np.linalg.LinAlgError(SINGULAR)
        return self


SINGULAR = "J_Bt is singular (the arm is stretched or folded)"
