"""Model-based task-space controllers: the exact-model oracle and the project's default.

Both invert the reduced dynamics in task space (Liu & Chen 2023, eq. 3, 9):
tau_X = M_X a + c_X + F_w, a = X_c_ddot + K_D (X_c_dot - X_dot) + K_P (X_c - X), where
F_w is the wrist wrench the gripper exerts on the plug as a generalized force in X (force in
the carrier frame at B_t, moment about B_t): the measured-force feedforward reading of eq. 28
(the environment's wrench on the plug is -F_w up to the plug's inertia). tau_theta = J_Bt^T tau_X.

- ``computed_torque`` (oracle): the true parameter set, no adaptation: the upper bound.
- ``nominal_rbf`` (default): the believed (uncertain) parameters plus the paper's adaptive
  networks (eq. 14-16) on the residual, with inputs scaled to the basis (docs/controllers.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model import task_space
from .base import Controller, Kinematics, Observation, Reference, wrist_wrench_in_X
from .rbf import RBFNetwork

__all__ = ["ModelBasedController"]


@dataclass
class ModelBasedController(Controller):
    """Computed torque in task space with optional adaptive residual.

    Attributes:
        omega: closed-loop natural frequency of the PD on each channel [rad/s].
        zeta: damping ratio [-].
        wrist_feedforward: add the measured wrist force (eq. 28 reading).
        network: adaptive residual f_hat (eq. 14-16), or None.
        lam: S = (X_c_dot - X_dot) + lam (X_c - X) drives the network [1/s].
        input_scale: divides the network inputs [X_delta, X_delta_dot, X_r, X_r_dot, X_r_ddot]
            so that they span the Gaussians' range [m or rad, /s, ..., /s²].
    """

    omega: float = 25.0
    zeta: float = 1.0
    wrist_feedforward: bool = True
    network: RBFNetwork | None = None
    lam: float = 10.0
    input_scale: tuple[float, ...] = (1e-2, 1e-1, 2.0, 0.1, 0.1)
    name: str = "computed_torque"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.S = np.zeros(4)
        self.f_hat = np.zeros(4)
        self.V = 0.0
        self._scale = np.asarray(self.input_scale, dtype=float)

    def reset(self) -> None:
        super().reset()
        if self.network is not None:
            self.network.reset()

    def law(self, obs: Observation, ref: Reference, kin: Kinematics) -> np.ndarray:
        e = self.X_c - kin.X
        e_dot = self.X_c_dot - kin.X_dot
        K_P, K_D = self.omega**2, 2.0 * self.zeta * self.omega
        a = self.X_c_ddot + K_D * e_dot + K_P * e
        M_theta, c_theta = kin.dynamics(obs.q_theta, obs.q_theta_dot)
        M_X, c_X = task_space(M_theta, c_theta, kin.J, kin.J_dot, obs.q_theta_dot)
        tau_X = M_X @ a + c_X
        if self.wrist_feedforward and ref.holding:
            tau_X = tau_X + wrist_wrench_in_X(obs, kin.X[3], kin.params.tool_length)
        if self.network is not None:
            self.S = e_dot + self.lam * e
            y = np.stack([e, e_dot, self.X_c, self.X_c_dot, self.X_c_ddot], axis=1) / self._scale
            self.f_hat = self.network.output(y)
            tau_X = tau_X + M_X @ self.f_hat
            self.network.update(self.S, self.dt)
            self.V = 0.5 * float(self.S @ M_X @ self.S)
        return tau_X

    def state(self) -> dict[str, float | np.ndarray]:
        out = super().state()
        if self.network is not None:
            out["S"] = self.S.copy()
            out["W_norm"] = np.linalg.norm(self.network.W_hat, axis=1)
            out["f_hat"] = self.f_hat.copy()
            out["V"] = self.V
        return out
