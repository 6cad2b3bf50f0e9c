"""Controllers of the spatial robot on its Pinocchio model (:mod:`spacerobot_mj.model.spatial`; no MuJoCo).

The task is nine-dimensional (docs/controllers.md, "The spatial robot"): the carrier's attitude R0 (3), the tracked
point's position p from O1 in the carrier frame (3) and its orientation R in the carrier frame (3), with
J_Bt = blockdiag(I3, J_rel) mapping v_theta = (omega0, theta_dot) to the task velocity. Orientation errors are on
SO(3): e_R = log(R R_d^T) (carrier frame) and e_0 = log(R0_d^T R0) (body frame), log the inverse of Rodrigues'
formula (``pinocchio.log3``).

The impedance of Liu & Chen 2023, eq. 6-7 acts along the stage's axis n (a direction of p) as an admittance,
M_Bt s_ddot + B_Bt s_dot + K_Bt s = F_yd - F_ref, p_c = p_d + n s (the planar law, :func:`~spacerobot_mj.model.
impedance.admittance_step`, with its force integral); the other eight task directions track the reference
rigidly (s = 0 there). The wrist wrench is fed forward through J_rel^T (eq. 28 read as the measured force, as the
planar default does): the hole's reaction is internal to the free-floating system, so it enters the reduced
dynamics through the arm's relative Jacobian alone (docs/controllers.md).

- :class:`SpatialImpedance` (``spatial_nominal``, the default): computed torque on the believed model,
  v_theta_dot = J_Bt^-1 (a - J_Bt_dot v_theta), a = X_c_ddot - K_D e_dot - K_P e (K_P = omega², K_D = 2 zeta
  omega), tau = M_theta v_theta_dot + c_theta (Liu & Chen 2023, eq. 2-3 and 9) + J_Bt^T W_wrist;
- ``spatial_pd``: the ablation, the paper's law with the network off (eq. 11, 17: tau_X = K_v (K_d e_dot + K_P
  e), Table 2's 5, 10, 10), no model, no feedforward.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import pinocchio as pin

from ..model.impedance import admittance_step
from ..model.spatial import SpatialModel
from ..model.spatial_params import SpatialRobotParams
from .base import IMPEDANCE_MODES, STUCK_FORCE_N, STUCK_SPEED_M_S
from .spatial_interface import SpatialObservation, SpatialReference
from .spatial_kernel import spatial_impedance_kernel

__all__ = ["ADMITTANCE", "NETWORK", "SpatialImpedance", "nominal", "nominal_rbf", "pd", "wrist_wrench_in_carrier"]

#: Liu & Chen 2023, Table 2's impedance (M_Bt [kg], B_Bt [N·s/m], K_Bt [N/m]) and the project's force integral
#: (k_i [1/s], its leak [1/s]; docs/controllers.md)
ADMITTANCE = {"M_Bt": 5.0, "B_Bt": 300.0, "K_Bt": 12000.0, "force_integral": 200.0, "integral_leak": 5.0}
#: the adaptive residual's defaults: the planar ``nominal_rbf``'s (Gamma 500, sigma 0.01; Table 2's centres -0.8..0.8
#: and width 3)
NETWORK = {"gamma": 500.0, "sigma": 0.01, "centres": tuple(np.linspace(-0.8, 0.8, 9).tolist()), "width": 3.0}


def wrist_wrench_in_carrier(
    R: np.ndarray, force: np.ndarray, torque: np.ndarray, r_wrist_from_point: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The wrist sensor's wrench (force [N] and torque [N·m] the gripper exerts on the plug, wrist frame) in the
    carrier frame, its moment taken about the tracked point: R is the wrist frame in the carrier frame,
    ``r_wrist_from_point`` the wrist point minus the tracked point (carrier frame) [m]."""
    f = R @ force
    r = r_wrist_from_point
    return f, R @ torque + np.array([r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]])


class SpatialImpedance:
    """Task-space computed torque on the believed model with the impedance along n (module docstring).

    Attributes (options):
        omega: natural frequency of each task channel's PD [rad/s].
        zeta: its damping ratio [-].
        law: "model" (computed torque, the default) or "pd" (the ablation: tau_X = K_v (K_d e_dot + K_P e)).
        pd_gains: (K_d [-], K_P [1/s], K_v [-]) of the ablation (Liu & Chen 2023, eq. 11 and 17, Table 2).
        rotation_scale: the ablation's gains on the tracked frame's orientation, times this [m²] (the paper's task
            has one angle; here the wrist's light roll and twist, ~1e-3 kg m², would make its damping K_v K_d =
            50 N·m·s/rad unstable at a 1 ms control period: 0.01 m² weighs an angle as the plug's 0.1 m lever).
        wrist_feedforward: feed the wrist wrench forward through J_Bt^T (law "model").
        admittance: the impedance gains (:data:`ADMITTANCE` keys).
        network: the adaptive residual (law "model"): None (off), or :data:`NETWORK`'s keys (Liu & Chen 2023, eq.
            14-16, as the planar ``nominal_rbf`` reads them: one network of 9 Gaussian nodes per task channel).
        lam: S = X_delta_dot + lam X_delta drives the network [1/s] (X_delta = X_c - X, Liu & Chen 2023, eq. 11).
        input_scale: divides the network inputs [X_delta, X_delta_dot, X_r, X_r_dot, X_r_ddot] (the planar
            default's: they span the Gaussians).
        compiled: law "model" without a network runs as one compiled kernel
            (:func:`~spacerobot_mj.controllers.spatial_kernel.spatial_impedance_kernel`); False runs the numpy
            path it is tested against (the same torques to round-off).
    """

    def __init__(self, omega: float = 25.0, zeta: float = 1.0, law: str = "model",
                 pd_gains: tuple[float, float, float] = (5.0, 10.0, 10.0), wrist_feedforward: bool = True,
                 admittance: dict | None = None, name: str = "spatial_nominal",
                 rotation_scale: float = 0.01, network: dict | None = None, lam: float = 10.0,
                 input_scale: tuple[float, ...] = (1e-2, 1e-1, 2.0, 0.1, 0.1),
                 compiled: bool = True) -> None:  # fmt: skip
        if law not in ("model", "pd"):
            raise ValueError(f"law must be 'model' or 'pd', got {law!r}")
        bad = sorted(set(admittance or {}) - set(ADMITTANCE))
        if bad:
            raise ValueError(f"admittance: unknown key {bad[0]!r}; valid: {', '.join(ADMITTANCE)}")
        self.omega, self.zeta, self.law, self.name = float(omega), float(zeta), law, name
        self.pd_gains = tuple(float(g) for g in pd_gains)
        self.rotation_scale = float(rotation_scale)
        bad = sorted(set(network or {}) - set(NETWORK))
        if bad:
            raise ValueError(f"network: unknown key {bad[0]!r}; valid: {', '.join(NETWORK)}")
        self.network = None if network is None else {**NETWORK, **network}
        self.lam, self.input_scale = float(lam), np.asarray(input_scale, dtype=float)
        if self.input_scale.shape != (5,) or (self.input_scale <= 0).any():
            raise ValueError(f"input_scale must be 5 positive numbers, got {input_scale!r}")
        self.wrist_feedforward = bool(wrist_feedforward)
        self.compiled = bool(compiled) and law == "model" and network is None
        self.gains = {**ADMITTANCE, **{k: float(v) for k, v in (admittance or {}).items()}}
        self._models: dict[tuple[bool, str], SpatialModel] = {}
        self._state: dict[str, Any] = {}

    # -- the protocol ------------------------------------------------------------------------
    def reset(self, belief: SpatialRobotParams, dt: float) -> Mapping[str, float]:
        """Build the believed models (held plug or not, tip or gripper tracked); returns the impedance gains it
        declares (the testbed integrates its own X_c from them: docs/metrics.md)."""
        self.belief, self.dt = belief, float(dt)
        self._models = {
            key: SpatialModel(belief, holding=key[0], task_frame=key[1])
            for key in ((True, "plug_tip"), (True, "gripper"), (False, "gripper"), (False, "plug_tip"))
        }
        self._x = np.zeros(4)  # the admittance's state [s, s_dot, s_ddot, F_i]
        if self.network is not None:
            self._c = np.asarray(self.network["centres"], dtype=float)
            self._W = np.zeros((9, self._c.size))  # W_hat, one row per task channel (Liu & Chen 2023, eq. 15)
        self._mode = 0
        self._o1 = np.array(belief.o1, dtype=float)
        tip = np.array(belief.plug.pos) + np.array([0.0, belief.tool_length, 0.0])
        self._wrist_in_task = {"plug_tip": -tip, "gripper": np.zeros(3)}  # the wrist from the tracked point [m]
        self._zero = np.zeros(3)
        self._gain_row = np.array([self.gains[k] for k in ADMITTANCE])
        return dict(self.gains)

    def state(self) -> Mapping[str, Any]:
        return self._state

    def compute(self, obs: SpatialObservation, ref: SpatialReference) -> np.ndarray:
        """Nine torques [N·m]: attitude (body x, y, z), then the six joints."""
        holding = ref.holding
        model = self._models[(holding, ref.tracked)].update_task(obs.carrier_quat, obs.carrier_rate, obs.q_arm,
                                                                  obs.qd_arm)  # fmt: skip
        T = model.tip_in_carrier
        R, p = T.rotation, T.translation - self._o1
        if self.compiled:
            return self._compute_compiled(model, R, p, obs, ref)
        J = model.J_rel
        twist = J @ obs.qd_arm
        R0 = model.R0
        r_wrist = R @ (self._wrist_in_task[ref.tracked] if holding else self._zero)
        f, m = wrist_wrench_in_carrier(R, obs.wrist_force, obs.wrist_torque, r_wrist)
        n = ref.axis
        F_meas = float(n @ f)
        s = self._admittance(ref, F_meas, float(n @ twist[:3]))
        p_c, v_c, a_c = ref.p_d + n * s[0], ref.v_d + n * s[1], ref.a_d + n * s[2]
        # task errors: position (carrier frame), orientation on SO(3) (carrier frame), attitude (body frame)
        e = np.concatenate([pin.log3(ref.R0_d.T @ R0), p - p_c, pin.log3(R @ ref.R_d.T)])
        R0d_in_body = R0.T @ ref.R0_d
        e_dot = np.concatenate([obs.carrier_rate - R0d_in_body @ ref.omega0_d, twist[:3] - v_c, twist[3:] - ref.w_d])
        if self.law == "pd":
            K_d, K_P, K_v = self.pd_gains
            tau_X = -K_v * (K_d * e_dot + K_P * e)  # Liu & Chen 2023, eq. 11 and 17 (network off), X_delta = -e
            tau_X[6:] *= self.rotation_scale
            tau = np.concatenate([tau_X[:3], J.T @ tau_X[3:]])
        else:
            K_P, K_D = self.omega**2, 2.0 * self.zeta * self.omega
            a = np.concatenate([R0d_in_body @ ref.alpha0_d, a_c, ref.dw_d]) - K_D * e_dot - K_P * e
            if self.network is not None:
                a += self._residual(ref, e, e_dot, p_c, v_c, a_c)
            v_dot = np.concatenate([a[:3], np.linalg.solve(J, a[3:] - model.dJ_rel_qd)])  # J_Bt^-1 (a - J_Bt_dot v)
            tau = model.M_theta @ v_dot + model.c_theta  # Liu & Chen 2023, eq. 2-3
            if self.wrist_feedforward:
                tau[3:] += J.T @ np.concatenate([f, m])  # eq. 28, measured-force reading
        self._state = {"s": float(s[0]), "F_meas": F_meas, "e": e}  # the gains: declared once by reset()
        if self.network is not None and self.law == "model":
            self._state.update(f_hat=self._f_hat, S=self._S, W_norm=np.linalg.norm(self._W, axis=1))
        return tau

    def _compute_compiled(self, model: SpatialModel, R: np.ndarray, p: np.ndarray, obs: SpatialObservation,
                          ref: SpatialReference) -> np.ndarray:  # fmt: skip
        """:meth:`compute`'s numpy path (law "model", no network) as one kernel call (same state, same torques)."""
        mode = IMPEDANCE_MODES.index(ref.impedance)
        if mode != self._mode:
            self._x[:] = 0.0
            self._mode = mode
        tau, e = np.empty(9), np.empty(9)
        offset = self._wrist_in_task[ref.tracked] if ref.holding else self._zero
        K_P, K_D = self.omega**2, 2.0 * self.zeta * self.omega
        s, F_meas = spatial_impedance_kernel(
            model.M_theta, model.c_theta, model.J_rel, model.dJ_rel_qd, model.R0, R, p, obs.carrier_rate,
            obs.qd_arm, obs.wrist_force, obs.wrist_torque, offset, ref.R0_d, ref.omega0_d, ref.alpha0_d, ref.p_d,
            ref.v_d, ref.a_d, ref.R_d, ref.w_d, ref.dw_d, ref.axis, float(ref.F_yd), mode, self._gain_row, self._x,
            self.dt, K_P, K_D, self.wrist_feedforward, tau, e,
        )  # fmt: skip
        self._state = {"s": s, "F_meas": F_meas, "e": e}
        return tau

    # -- the adaptive residual ----------------------------------------------------------------
    def _residual(self, ref: SpatialReference, e: np.ndarray, e_dot: np.ndarray, p_c: np.ndarray, v_c: np.ndarray,
                  a_c: np.ndarray) -> np.ndarray:  # fmt: skip
        """f_hat [m/s², rad/s²] added to the task acceleration, then the weights' update (Liu & Chen 2023, eq.
        14-16 on nine channels): S = X_delta_dot + lam X_delta (eq. 11 with K_d = 1), inputs y_i = [X_delta_i,
        X_delta_dot_i, X_r_i, X_r_dot_i, X_r_ddot_i] / input_scale with X_r the compliant reference (attitude and
        orientation as rotation vectors), Phi_ij = exp(-|y_i - c_j 1|² / (2 b²)) (eq. 14), f_hat_i = W_hat_i^T Phi_i
        (eq. 15) with the weights before this step's W_hat_i += dt Gamma (S_i Phi_i - sigma W_hat_i) (eq. 16)."""
        net = self.network
        assert net is not None
        X_delta, X_delta_dot = -e, -e_dot
        S = X_delta_dot + self.lam * X_delta
        X_r = np.concatenate([pin.log3(ref.R0_d), p_c, pin.log3(ref.R_d)])
        X_r_dot = np.concatenate([ref.omega0_d, v_c, ref.w_d])
        X_r_ddot = np.concatenate([ref.alpha0_d, a_c, ref.dw_d])
        y = np.column_stack([X_delta, X_delta_dot, X_r, X_r_dot, X_r_ddot]) / self.input_scale
        d2 = ((y[:, None, :] - self._c[None, :, None]) ** 2).sum(axis=2)
        Phi = np.exp(-d2 / (2.0 * net["width"] ** 2))  # Liu & Chen 2023, eq. 14
        f_hat = (self._W * Phi).sum(axis=1)  # eq. 15
        self._W += self.dt * net["gamma"] * (S[:, None] * Phi - net["sigma"] * self._W)  # eq. 16
        self._f_hat, self._S = f_hat, S
        return f_hat

    # -- the impedance -----------------------------------------------------------------------
    def _admittance(self, ref: SpatialReference, F_meas: float, speed: float) -> np.ndarray:
        """Liu & Chen 2023, eq. 6-7 along n (the planar law), restarted where the mode changes: [s, s_dot, s_ddot]."""
        mode = IMPEDANCE_MODES.index(ref.impedance)
        if mode != self._mode:
            self._x[:] = 0.0
            self._mode = mode
        if mode == 0:
            return np.zeros(3)
        g = self.gains
        e_F = ref.F_yd - (F_meas if ref.impedance == "measured" else 0.0)
        stuck = abs(F_meas) > STUCK_FORCE_N and abs(speed) < STUCK_SPEED_M_S
        admittance_step(self._x, self.dt, g["M_Bt"], g["B_Bt"], g["K_Bt"], g["force_integral"], g["integral_leak"],
                        e_F, stuck)  # fmt: skip
        return self._x[:3].copy()


def nominal(omega: float = 25.0, zeta: float = 1.0, wrist_feedforward: bool = True,
             admittance: dict | None = None) -> SpatialImpedance:  # fmt: skip
    """default: nominal-model computed torque + impedance along n + wrist feedforward (the spatial robot)"""
    return SpatialImpedance(omega, zeta, "model", wrist_feedforward=wrist_feedforward, admittance=admittance)


def nominal_rbf(omega: float = 25.0, zeta: float = 1.0, network: dict | None = None, lam: float = 10.0,
                admittance: dict | None = None) -> SpatialImpedance:  # fmt: skip
    """spatial_nominal plus the paper's adaptive RBF networks on the residual (Liu & Chen 2023, eq. 14-16)"""
    return SpatialImpedance(omega, zeta, "model", admittance=admittance, name="spatial_nominal_rbf",
                            network={**NETWORK, **(network or {})}, lam=lam)  # fmt: skip


def pd(K_d: float = 5.0, K_P: float = 10.0, K_v: float = 10.0, rotation_scale: float = 0.01,
       admittance: dict | None = None) -> SpatialImpedance:  # fmt: skip
    """the paper's law with the RBFNN off, lifted to the spatial task (its ablation; Table 2's gains)"""
    return SpatialImpedance(law="pd", pd_gains=(K_d, K_P, K_v), admittance=admittance, name="spatial_pd",
                            rotation_scale=rotation_scale)  # fmt: skip
