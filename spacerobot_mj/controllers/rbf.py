"""The paper's adaptive RBF neural-network controller and its ablation (Liu & Chen 2023, eq. 11-17).

As specified (docs/controllers.md, and ../shared/notes/paper-reading.md section 5):
S = K_d X_delta_dot + K_P X_delta (eq. 11), X_delta = X_r - X with X_r = X_c (eq. 10);
four networks, one per channel i, input y_i = [X_delta_i, X_delta_dot_i, X_r_i, X_r_dot_i, X_r_ddot_i]
(the reading of eq. 14 after Lewis et al. 1995), nine Gaussian nodes
Phi_j = exp(-||y_i - c_j 1||² / (2 b²)) with c_j = -0.8 .. 0.8 and b = 3 (Table 2);
update W_hat_i <- W_hat_i + dt Gamma (S_i Phi_i - sigma W_hat_i) (eq. 16, explicit Euler);
tau_X = W_hat^T Phi + K_v S (eq. 17 with the K_v K_d X_delta_dot reading), tau_theta = J_Bt^T tau_X.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model import task_space
from .base import Controller, Kinematics, Observation, Reference

__all__ = ["RBFNetwork", "RBFController"]

#: Table 2 of Liu & Chen 2023 (c: one shared list over all input dimensions, 9 nodes).
CENTRES = np.linspace(-0.8, 0.8, 9)


@dataclass
class RBFNetwork:
    """Four per-channel Gaussian RBF networks with the sigma-modified update (eq. 14-16).

    Attributes:
        centres: c_j [-], shared over the 5 input dimensions.
        width: b [-].
        gamma: Gamma, adaptation gain [-] (Table 2: 25).
        sigma: leakage [-] (Table 2: 0.3).
    """

    centres: np.ndarray = field(default_factory=lambda: CENTRES.copy())
    width: float = 3.0
    gamma: float = 25.0
    sigma: float = 0.3

    def __post_init__(self) -> None:
        self.W_hat = np.zeros((4, self.centres.size))
        self.Phi = np.zeros((4, self.centres.size))

    def reset(self) -> None:
        self.W_hat[:] = 0.0

    def basis(self, y: np.ndarray) -> np.ndarray:
        """Phi (4 x p) for the inputs y (4 channels x n) (Liu & Chen 2023, eq. 14).

        ||y_i - c_j 1||² = sum(y_i²) - 2 c_j sum(y_i) + n c_j², evaluated from per-channel sums.
        """
        c = self.centres
        d2 = (y * y).sum(axis=1)[:, None] - 2.0 * y.sum(axis=1)[:, None] * c[None, :] + y.shape[1] * (c * c)[None, :]
        return np.exp(-d2 * (0.5 / self.width**2))

    def output(self, y: np.ndarray) -> np.ndarray:
        """f_hat = W_hat^T Phi per channel (Liu & Chen 2023, eq. 15)."""
        self.Phi = self.basis(y)
        return (self.W_hat * self.Phi).sum(axis=1)

    def update(self, S: np.ndarray, dt: float) -> None:
        """W_hat_i += dt Gamma (S_i Phi_i - sigma W_hat_i) (Liu & Chen 2023, eq. 16)."""
        self.W_hat += dt * self.gamma * (S[:, None] * self.Phi - self.sigma * self.W_hat)


@dataclass
class RBFController(Controller):
    """Liu & Chen 2023, eq. 11-17 with Table 2 gains; ``network=None`` is the paper's "RBFNN off".

    Attributes:
        K_d, K_P, K_v: diagonal gains of eq. 11 and 17 [-] (Table 2: 5, 10, 10).
        network: the adaptive RBF networks, or None.
    """

    K_d: float = 5.0
    K_P: float = 10.0
    K_v: float = 10.0
    network: RBFNetwork | None = field(default_factory=RBFNetwork)
    log_lyapunov: bool = True
    name: str = "rbf"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.S = np.zeros(4)
        self.f_hat = np.zeros(4)
        self.V = float("nan")

    def reset(self) -> None:
        super().reset()
        if self.network is not None:
            self.network.reset()

    def law(self, obs: Observation, ref: Reference, kin: Kinematics) -> np.ndarray:
        X_delta = self.X_c - kin.X  # eq. 10 with X_r = X_c
        X_delta_dot = self.X_c_dot - kin.X_dot
        self.S = self.K_d * X_delta_dot + self.K_P * X_delta  # eq. 11
        tau_X = self.K_v * self.S
        if self.network is not None:
            y = np.stack([X_delta, X_delta_dot, self.X_c, self.X_c_dot, self.X_c_ddot], axis=1)
            self.f_hat = self.network.output(y)
            tau_X = tau_X + self.f_hat  # eq. 17
            self.network.update(self.S, self.dt)  # eq. 16
        if self.log_lyapunov:
            # First term of eq. 19, V_S = 1/2 S^T M_X K_d^-1 S, with the controller's own M_X (logging only).
            M_theta, c_theta = kin.dynamics(obs.q_theta, obs.q_theta_dot)
            M_X, _ = task_space(M_theta, c_theta, kin.J, kin.J_dot, obs.q_theta_dot)
            self.V = 0.5 * float(self.S @ M_X @ self.S) / self.K_d
        return tau_X

    def state(self) -> dict[str, float | np.ndarray]:
        out = super().state()
        out["S"] = self.S.copy()
        out["V"] = self.V
        if self.network is not None:
            out["W_norm"] = np.linalg.norm(self.network.W_hat, axis=1)
            out["f_hat"] = self.f_hat.copy()
        return out
