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
  networks (eq. 14-16) on the residual, with inputs scaled to the basis (docs/controllers.md), and the
  selective compliance about the tip (:mod:`.compliance`) in contact.

The fed-forward wrench may pass first-order low-passes, its component along the task axis n at
``wrist_lowpass_hz`` and the rest at ``wrist_lowpass_lateral_hz`` (off by default; the sensor pre-stage switches them
on once it sees real sensors, docs/controllers.md). Why: fed forward raw through a delayed sensor, the wrench closes
a loop of gain one around a stiff contact (the arm pushes what it felt, a few steps late), whose modes at the delay's
frequencies (~300 Hz at 2 ms) ripple the axial contact force by 1.5 N rms (5.2, jammed); and across n, with a heavier
believed plug than the real one, the plug-inertia compensation over-subtracts, a delayed acceleration feedback of gain
near one that rings at ~100 Hz (5.3 after the grasp: 75 N rms lateral wrist force at a 2x payload belief).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from ..model._jit import njit
from ..model.dynamics import payload_motion_kernel
from ..model.kinematics import mul_acc_kernel, mul_kernel, mul_t_kernel
from ..model.params import RobotParams
from .base import ImpedanceController, Kinematics, wrench_in_X, wrist_force_in_carrier
from .compliance import TipCompliance, tip_compliance_kernel
from .interface import Observation, Reference
from .rbf import NO_NETWORK, RBFNetwork, network_inputs, quadratic_form, rbf_output_kernel, rbf_update_kernel

__all__ = [
    "MODEL_BASED_LAW",
    "ModelBasedController",
    "NO_COMPLIANCE",
    "computed_torque_kernel",
    "contact_wrench_kernel",
    "model_based_torque_kernel",
    "nominal_rbf_kernel",
]

_F = np.float64


@dataclass
class ModelBasedController(ImpedanceController):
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
        compliance: the selective compliance about the tip (:class:`~.compliance.TipCompliance`, or a table of
            its fields), or None (stiff across n).
        wrist_lowpass_hz: first-order low-pass of the fed-forward wrench's component along n [Hz]; 0 = none.
        wrist_lowpass_lateral_hz: the same for the rest of it (across n) [Hz]; 0 = none.
    """

    omega: float = 25.0
    zeta: float = 1.0
    wrist_feedforward: bool = True
    delay_compensation: bool = False
    network: RBFNetwork | None = None
    lam: float = 10.0
    input_scale: tuple[float, ...] = (1e-2, 1e-1, 2.0, 0.1, 0.1)
    compliance: TipCompliance | None = None
    wrist_lowpass_hz: float = 0.0
    wrist_lowpass_lateral_hz: float = 0.0
    name: str = "computed_torque"

    def __post_init__(self) -> None:
        if isinstance(self.compliance, dict):
            self.compliance = _compliance_from(self.compliance)
        super().__post_init__()
        self.V = 0.0
        self._prev: np.ndarray | None = None
        self._law = np.zeros(1, dtype=MODEL_BASED_LAW)
        self.S, self.f_hat = self._law["S"][0], self._law["f_hat"][0]
        self._W_extra = self._law["W_extra"][0]
        self._W_extra_set = False  # W_extra holds a nonzero estimate (else it is zero: not rewritten each step)
        self._tau = self._law["tau"][0]  # the kernel's output torque (a view: field access is costly per step)
        self._comp = self.compliance.rec if self.compliance is not None else NO_COMPLIANCE.copy()
        self._s_tip = self._comp["x"][0][0]  # [s_x, s_phi]: a view, the same object every step (state())
        self._comp_used = False  # the compliance ran since its last reset (the tip was tracked)
        self._pack_gains()

    def options_changed(self) -> None:
        """Repack the gains after options were set mid-run (the sensor pre-stage's ``engage``)."""
        self._pack_gains()

    def _pack_gains(self) -> None:
        law = self._law
        law["omega"], law["zeta"], law["lam"] = self.omega, self.zeta, self.lam
        law["dt"] = self.dt if self.dt is not None else float("nan")
        law["scale"] = self.input_scale
        law["adaptive"] = self.network is not None
        law["wrist_feedforward"], law["force_feedforward"] = self.wrist_feedforward, self.force_feedforward
        dt = float(law["dt"][0])
        law["ff_alpha"] = _low_pass_coefficient(self.wrist_lowpass_hz, dt)
        law["ff_alpha_lat"] = _low_pass_coefficient(self.wrist_lowpass_lateral_hz, dt)
        if self.compliance is not None:
            self.compliance.pack()
            self.compliance.set_dt(dt)

    def reset(self, belief: RobotParams | None = None, dt: float | None = None) -> None:
        super().reset(belief, dt)
        self._pack_gains()
        self._prev = None
        self._law["W_started"] = False
        if self.compliance is not None:
            self.compliance.reset()
        self._comp_used = False
        if self.network is not None:
            self.network.reset()

    def torque(self, obs: Observation, ref: Reference, kin: Kinematics) -> np.ndarray:
        """The inner law in one compiled call (:func:`model_based_torque_kernel`); the oracle's estimate of the
        plug's inertial wrench (``delay_compensation``) is computed here first and subtracted in it."""
        if self.wrist_feedforward and ref.holding and self.delay_compensation:
            self._W_extra[:] = -self._payload_inertia(kin, obs.q_theta, obs.q_theta_dot)
            self._W_extra_set = True
        else:
            if self._W_extra_set:
                self._W_extra[:] = 0.0
                self._W_extra_set = False
            self._prev = None
        net = self.network.rec if self.network is not None else NO_NETWORK
        # The compliance is about the plug's tip: only while X is the tip (docs/controllers.md). Tracking another
        # point it is off and at rest (s = 0, compliant 0), so a later tip stage starts from X_c = X_d.
        if ref.tracked == "plug_tip":
            comp, self._comp_used = self._comp, True
        else:
            comp = NO_COMPLIANCE
            if self._comp_used and self.compliance is not None:
                self.compliance.reset()
                self._comp_used = False
        contact_wrench_kernel(self._law, comp, self.admittance.rec, kin.buf, obs.wrist_force, obs.wrist_torque,
                              kin.params.tool_length, ref.holding)  # fmt: skip
        self.V = model_based_torque_kernel(self._law, net, kin.buf, self.admittance.rec)
        return self._tau.copy()

    def _payload_inertia(self, kin: Kinematics, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """The plug's inertial wrench the wrist reading holds, in X coordinates [N, N·m]."""
        p = kin.params.payload
        if p is None or not kin.holds_payload:
            raise ValueError("delay compensation needs the held payload in the parameter set")
        m = np.empty(5)
        payload_motion_kernel(kin.packed, q, qd, m)  # v_com (2), omega (clockwise), r (2)
        prev, self._prev = self._prev, m
        if prev is None:
            return np.zeros(4)
        ax, ay = (m[0] - prev[0]) / self.dt, (m[1] - prev[1]) / self.dt
        alpha_ccw = -(m[2] - prev[2]) / self.dt
        fx, fy = p.mass * ax, p.mass * ay
        m_wrist = p.inertia * alpha_ccw + (m[3] * fy - m[4] * fx)
        c0, s0 = math.cos(q[0]), math.sin(q[0])
        f_carrier = np.array([c0 * fx - s0 * fy, s0 * fx + c0 * fy])
        return wrench_in_X(f_carrier, m_wrist, float(kin.X[3]), kin.params.tool_length)

    def state(self) -> dict[str, float | np.ndarray]:
        out = super().state()
        if self.compliance is not None:
            out["s_tip"] = self._s_tip
            out["compliant"] = float(self._comp["active"][0])
        if self.network is not None:
            out["S"] = self.S
            out["W_norm"] = self._weight_norms()
            out["f_hat"] = self.f_hat
            out["V"] = self.V
        return out


#: The inner law's record (one per :class:`ModelBasedController`): gains and flags (copied at construction and
#: reset), this step's extra wrench, and the outputs.
MODEL_BASED_LAW = np.dtype(
    [
        ("omega", _F),  # natural frequency of the PD [rad/s]
        ("zeta", _F),  # its damping ratio [-]
        ("lam", _F),  # S = X_delta_dot + lam X_delta [1/s]
        ("dt", _F),  # control period [s]
        ("scale", _F, (5,)),  # divides the network inputs [m or rad, /s, ..., /s²]
        ("adaptive", np.bool_),  # the network is on
        ("wrist_feedforward", np.bool_),  # add the measured wrist wrench (eq. 28 reading)
        ("force_feedforward", np.bool_),  # add n F_yd (eq. 28 reading)
        ("W_extra", _F, (4,)),  # added to the wrist wrench: minus the plug's inertial wrench (oracle) [N, N·m]
        ("ff_alpha", _F),  # low-pass coefficient of the wrench's component along n, dt / (dt + 1/(2 pi f)); 1: none
        ("ff_alpha_lat", _F),  # the same across n
        ("W_started", np.bool_),  # the low-passes have their first sample
        ("F_n_f", _F),  # the low-passed component along n [N]
        ("W_lat_f", _F, (4,)),  # the low-passed rest [N, N·m]
        ("W", _F, (4,)),  # the contact wrench this step, as fed forward and seen by the compliance [N, N·m]
        ("tau_X", _F, (4,)),  # task-space force [N, N·m]
        ("S", _F, (4,)),  # the networks' error signal
        ("f_hat", _F, (4,)),  # the networks' output (eq. 15) [m/s² or rad/s²]
        ("tau", _F, (4,)),  # tau_theta [N·m]
    ]
)


@njit
def computed_torque_kernel(law: np.ndarray, kin: np.ndarray, imp: np.ndarray, W: np.ndarray) -> None:
    """tau_X = M_X a + c_X + W into ``law`` (:data:`MODEL_BASED_LAW`), a = X_c_ddot + K_D (X_c_dot - X_dot) +
    K_P (X_c - X): the task-space model of Liu & Chen 2023, eq. 3 and 9, inverted; K_P = omega², K_D = 2 zeta omega.
    ``kin``: the model at this state (LAYOUT), ``imp``: X_c.. from the outer loop (IMPEDANCE), W [N, N·m].
    """
    g, k, r = law[0], kin[0], imp[0]
    K_P, K_D = g.omega * g.omega, 2.0 * g.zeta * g.omega
    a = r.X_c_ddot + K_D * (r.X_c_dot - k.X_dot) + K_P * (r.X_c - k.X)
    g.tau_X[:] = k.c_X + W
    mul_acc_kernel(k.M_X, a, g.tau_X)  # Liu & Chen 2023, eq. 9: tau_X = M_X a + c_X + W


@njit
def nominal_rbf_kernel(law: np.ndarray, net: np.ndarray, kin: np.ndarray, imp: np.ndarray, W: np.ndarray) -> float:
    """Computed torque plus the adaptive residual M_X f_hat into ``law``; returns V = 1/2 S^T M_X S.

    S = X_delta_dot + lam X_delta; network inputs y_i = [X_delta_i, X_delta_dot_i, X_c_i, X_c_dot_i,
    X_c_ddot_i] / scale (Liu & Chen 2023, eq. 14), f_hat = W_hat^T Phi (eq. 15) with the weights before this
    step's update (eq. 16).
    """
    g, k, r = law[0], kin[0], imp[0]
    computed_torque_kernel(law, kin, imp, W)
    X_delta = r.X_c - k.X  # Liu & Chen 2023, eq. 10, X_r = X_c
    X_delta_dot = r.X_c_dot - k.X_dot
    g.S[:] = X_delta_dot + g.lam * X_delta
    rbf_output_kernel(net, network_inputs(X_delta, X_delta_dot, imp, g.scale), g.f_hat)  # Liu & Chen 2023, eq. 14-15
    M_X_f_hat = np.empty(4)
    mul_kernel(k.M_X, g.f_hat, M_X_f_hat)
    g.tau_X[:] += M_X_f_hat  # the residual enters as an acceleration
    rbf_update_kernel(net, g.S, g.dt)  # Liu & Chen 2023, eq. 16
    return 0.5 * quadratic_form(k.M_X, g.S)


@njit
def contact_wrench_kernel(law: np.ndarray, comp: np.ndarray, imp: np.ndarray, kin: np.ndarray, fw: np.ndarray,
                          m_w: float, L_t: float, holding: bool) -> None:  # fmt: skip
    """The sensed contact wrench into ``law`` (:data:`MODEL_BASED_LAW`) W, then the selective compliance about the
    tip on the compliant reference of ``imp`` (:func:`~.compliance.tip_compliance_kernel`, ``comp``).

    W = W_extra, plus the wrist wrench (force ``fw`` [N] in the wrist frame, moment ``m_w`` [N·m] about the wrist,
    tool length ``L_t`` [m]) in X if the plug is held and ``wrist_feedforward`` (the eq. 28 reading). With a
    low-pass on (ff_alpha or ff_alpha_lat < 1), W is split into its component along n, F_n = n·W, and the rest,
    W_lat = W - F_n n; each passes a first-order low-pass (F_f += ff_alpha (F_n - F_f), W_lat,f += ff_alpha_lat
    (W_lat - W_lat,f), from the first sample) and W = W_lat,f + F_f n.
    """
    g, k = law[0], kin[0]
    W = g.W_extra.copy()
    if g.wrist_feedforward and holding:
        W += wrench_in_X(wrist_force_in_carrier(fw, k.X[3]), m_w, k.X[3], L_t)
    if g.ff_alpha < 1.0 or g.ff_alpha_lat < 1.0:
        n = imp[0].n
        F_n = W[0] * n[0] + W[1] * n[1] + W[2] * n[2] + W[3] * n[3]
        W_lat = W - F_n * n
        if g.W_started:
            g.F_n_f += g.ff_alpha * (F_n - g.F_n_f)
            g.W_lat_f[:] += g.ff_alpha_lat * (W_lat - g.W_lat_f)
        else:
            g.F_n_f = F_n
            g.W_lat_f[:] = W_lat
            g.W_started = True
        W = g.W_lat_f + g.F_n_f * n
    g.W[:] = W
    tip_compliance_kernel(comp, imp, kin, g.W)


@njit
def model_based_torque_kernel(law: np.ndarray, net: np.ndarray, kin: np.ndarray, imp: np.ndarray) -> float:
    """The whole inner law into ``law`` (:data:`MODEL_BASED_LAW`): tau_X and tau_theta = J_Bt^T tau_X
    (Liu & Chen 2023, eq. 9); returns V (0 without the network).

    With W the contact wrench of this step (:func:`contact_wrench_kernel`): computed torque, with the adaptive
    residual if ``adaptive``; plus n F_yd if ``force_feedforward`` and the impedance is on (eq. 28 read as a force
    feedforward).
    """
    g, k, r = law[0], kin[0], imp[0]
    V = 0.0
    if g.adaptive:
        V = nominal_rbf_kernel(law, net, kin, imp, g.W)
    else:
        computed_torque_kernel(law, kin, imp, g.W)
    if g.force_feedforward and r.mode != 0:
        g.tau_X[:] += r.n * r.F_yd
    mul_t_kernel(k.J, g.tau_X, g.tau)  # Liu & Chen 2023, eq. 9
    return V


def _low_pass_coefficient(f_hz: float, dt: float) -> float:
    """dt / (dt + 1 / (2 pi f)), the first-order low-pass of cut-off ``f_hz`` [Hz] at period ``dt`` [s]; 1 = none."""
    f = float(f_hz)
    return dt / (dt + 1.0 / (2.0 * math.pi * f)) if f > 0.0 and math.isfinite(dt) else 1.0


#: A disabled compliance record: what a controller without the compliance passes to :func:`contact_wrench_kernel`.
NO_COMPLIANCE = TipCompliance(enabled=False).rec


def _compliance_from(options: dict) -> TipCompliance:
    """A :class:`~.compliance.TipCompliance` from a table of its fields (unknown keys: a one-line error)."""
    valid = tuple(f.name for f in fields(TipCompliance) if f.init)
    bad = [k for k in options if k not in valid]
    if bad:
        raise ValueError(f"compliance: unknown option {bad[0]!r}; valid: {', '.join(valid)}")
    return TipCompliance(**options)
