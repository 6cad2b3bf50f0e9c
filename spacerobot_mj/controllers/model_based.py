"""Model-based task-space controllers: the exact-model oracle and the project's default.

Both invert the reduced dynamics in task space (Liu & Chen 2023, eq. 3, 9):
tau_X = M_X a + c_X + F_w, a = X_c_ddot + K_D (X_c_dot - X_dot) + K_P (X_c - X), where
F_w is the contact part of the wrist wrench as a generalized force in X (force in the carrier
frame at B_t, moment about B_t): the measured-force feedforward reading of eq. 28. M_X and c_X
include the plug: plug-hole contact is internal to the momentum-conserving system, so it enters
through J_Bt^T alone. (An arm-only model with the raw wrist wrench would be wrong: the arm alone
is not momentum-conserving under the plug's reaction.) The default feeds the raw reading (its
plug inertia, ~m_p a, is counted twice; the network absorbs it); the oracle subtracts an estimate
of the plug's inertial wrench. tau_theta = J_Bt^T tau_X.

- ``computed_torque`` (oracle): the true parameter set, no adaptation: the upper bound.
- ``nominal_rbf`` (default): the believed (uncertain) parameters plus the paper's adaptive
  networks (eq. 14-16) on the residual, with inputs scaled to the basis (docs/controllers.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model import payload_motion
from ..model._jit import njit
from .base import Controller, Kinematics, Observation, Reference, wrench_in_X, wrist_wrench_in_X
from .rbf import RBFNetwork, rbf_output_kernel, rbf_update_kernel

__all__ = ["ModelBasedController", "computed_torque_kernel", "nominal_rbf_kernel"]


@dataclass
class ModelBasedController(Controller):
    """Computed torque in task space with optional adaptive residual.

    Attributes:
        omega: closed-loop natural frequency of the PD on each channel [rad/s].
        zeta: damping ratio [-].
        wrist_feedforward: add the measured wrist wrench (eq. 28 reading).
        delay_compensation: use the full model (with the plug; contact is internal to the
            momentum-conserving system) and feed forward only the contact part of the wrist wrench:
            the reading minus the plug's inertial wrench, from its world velocity (carrier
            velocity by momentum conservation) differenced over the last step (docs/controllers.md).
        network: adaptive residual f_hat (eq. 14-16), or None.
        lam: S = (X_c_dot - X_dot) + lam (X_c - X) drives the network [1/s].
        input_scale: divides the network inputs [X_delta, X_delta_dot, X_r, X_r_dot, X_r_ddot]
            so that they span the Gaussians' range [m or rad, /s, ..., /s²].
    """

    omega: float = 25.0
    zeta: float = 1.0
    wrist_feedforward: bool = True
    delay_compensation: bool = False
    network: RBFNetwork | None = None
    lam: float = 10.0
    input_scale: tuple[float, ...] = (1e-2, 1e-1, 2.0, 0.1, 0.1)
    name: str = "computed_torque"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.S = np.zeros(4)
        self.f_hat = np.zeros(4)
        self.V = 0.0
        self._prev = None
        self._scale = np.asarray(self.input_scale, dtype=float)
        self._W = np.zeros(4)
        self._tau_X = np.zeros(4)

    def reset(self) -> None:
        super().reset()
        self._prev = None
        if self.network is not None:
            self.network.reset()

    def law(self, obs: Observation, ref: Reference, kin: Kinematics) -> np.ndarray:
        q, qd = obs.q_theta, obs.q_theta_dot
        W = self._W
        if self.wrist_feedforward and ref.holding:
            W = wrist_wrench_in_X(obs, float(kin.X[3]), kin.params.tool_length)
            if self.delay_compensation:
                W = W - self._payload_inertia(kin, q, qd)
        else:
            self._prev = None
        net = self.network
        if net is None:
            computed_torque_kernel(self.X_c, self.X_c_dot, self.X_c_ddot, kin.X, kin.X_dot, kin.M_X, kin.c_X, W,
                                   self.omega, self.zeta, self._tau_X)  # fmt: skip
        else:
            self.V = nominal_rbf_kernel(self.X_c, self.X_c_dot, self.X_c_ddot, kin.X, kin.X_dot, kin.M_X, kin.c_X, W,
                                        self.omega, self.zeta, self.lam, self._scale, net.W_hat, net.Phi, net.centres,
                                        net.width, net.gamma, net.sigma, self.dt, self._tau_X, self.S,
                                        self.f_hat)  # fmt: skip
        return self._tau_X

    def _payload_inertia(self, kin: Kinematics, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The plug's inertial wrench the wrist reading holds, in X coordinates [N, N·m]."""
        v, w, r = payload_motion(kin.params, q, qd)
        prev, self._prev = self._prev, (v, w)
        if prev is None:
            return np.zeros(4)
        p = kin.params.payload
        a = (v - prev[0]) / self.dt
        alpha_ccw = -(w - prev[1]) / self.dt
        f_world = p.mass * a
        m_wrist = p.inertia * alpha_ccw + (r[0] * f_world[1] - r[1] * f_world[0])
        c0, s0 = np.cos(q[0]), np.sin(q[0])
        f_carrier = np.array([c0 * f_world[0] - s0 * f_world[1], s0 * f_world[0] + c0 * f_world[1]])
        return wrench_in_X(f_carrier, m_wrist, kin.X[3], kin.params.tool_length)

    def state(self) -> dict[str, float | np.ndarray]:
        out = super().state()
        if self.network is not None:
            out["S"] = self.S.copy()
            out["W_norm"] = np.linalg.norm(self.network.W_hat, axis=1)
            out["f_hat"] = self.f_hat.copy()
            out["V"] = self.V
        return out


@njit
def computed_torque_kernel(X_c: np.ndarray, X_c_dot: np.ndarray, X_c_ddot: np.ndarray, X: np.ndarray,
                           X_dot: np.ndarray, M_X: np.ndarray, c_X: np.ndarray, W: np.ndarray, omega: float,
                           zeta: float, tau_X: np.ndarray) -> None:  # fmt: skip
    """tau_X = M_X a + c_X + W, a = X_c_ddot + K_D (X_c_dot - X_dot) + K_P (X_c - X) (eq. 3, 9 inverted)."""
    K_P, K_D = omega * omega, 2.0 * zeta * omega
    a = np.empty(4)
    for i in range(4):
        a[i] = X_c_ddot[i] + K_D * (X_c_dot[i] - X_dot[i]) + K_P * (X_c[i] - X[i])
    for i in range(4):
        acc = c_X[i] + W[i]
        for k in range(4):
            acc += M_X[i, k] * a[k]
        tau_X[i] = acc


@njit
def nominal_rbf_kernel(X_c: np.ndarray, X_c_dot: np.ndarray, X_c_ddot: np.ndarray, X: np.ndarray,
                       X_dot: np.ndarray, M_X: np.ndarray, c_X: np.ndarray, W: np.ndarray, omega: float,
                       zeta: float, lam: float, scale: np.ndarray, W_hat: np.ndarray, Phi: np.ndarray,
                       centres: np.ndarray, width: float, gamma: float, sigma: float, dt: float,
                       tau_X: np.ndarray, S: np.ndarray, f_hat: np.ndarray) -> float:  # fmt: skip
    """Computed torque plus the adaptive residual M_X f_hat; returns V = 1/2 S^T M_X S.

    S = e_dot + lam e; network inputs y_i = [e_i, e_dot_i, X_c_i, X_c_dot_i, X_c_ddot_i] / scale
    (eq. 14), f_hat = W_hat^T Phi (eq. 15) with the weights before this step's update (eq. 16).
    """
    computed_torque_kernel(X_c, X_c_dot, X_c_ddot, X, X_dot, M_X, c_X, W, omega, zeta, tau_X)
    y = np.empty((4, 5))
    for i in range(4):
        e, e_dot = X_c[i] - X[i], X_c_dot[i] - X_dot[i]
        S[i] = e_dot + lam * e
        y[i, 0] = e / scale[0]
        y[i, 1] = e_dot / scale[1]
        y[i, 2] = X_c[i] / scale[2]
        y[i, 3] = X_c_dot[i] / scale[3]
        y[i, 4] = X_c_ddot[i] / scale[4]
    rbf_output_kernel(W_hat, y, centres, width, Phi, f_hat)
    V = 0.0
    for i in range(4):
        acc = 0.0
        accS = 0.0
        for k in range(4):
            acc += M_X[i, k] * f_hat[k]
            accS += M_X[i, k] * S[k]
        tau_X[i] += acc
        V += 0.5 * S[i] * accS
    rbf_update_kernel(W_hat, Phi, S, dt, gamma, sigma)
    return V
