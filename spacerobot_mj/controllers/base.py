"""The controller interface and the impedance outer loop shared by every controller.

A controller sees only what a real robot senses (:class:`Observation`) and what the mission
asks (:class:`Reference`); it returns the four actuator torques tau = [tau0, tau1, tau2, tau3]
[N·m]. It never sees MuJoCo, contacts, true parameters or the carrier position.

Impedance (Liu & Chen 2023, eq. 6-7) is read as an outer admittance filter along the task axis n
(docs/controllers.md): M_Bt s_ddot + B_Bt s_dot + K_Bt s = F_yd - F_ref, X_c = X_d + n s, with
F_ref = 0 ("virtual", the paper's reading, whose offset F_yd / K_Bt is its 8e-4 m) or
F_ref = F_meas ("measured", the wrist sensor). The inner law tracks X_c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model import TaskModel
from ..model._jit import njit
from ..model.params import RobotParams

__all__ = [
    "Observation",
    "Reference",
    "Kinematics",
    "Admittance",
    "Controller",
    "compose_kernel",
    "wrench_in_X",
    "wrist_force_in_carrier",
]

IMPEDANCE_MODES = ("off", "virtual", "measured")
STUCK_FORCE_N = 1.0  # wrist force along n above which the plug is taken to be in contact [N]
STUCK_SPEED_M_S = 5e-4  # plug speed along n below which it is taken to be stuck [m/s]


@dataclass
class Observation:
    """What the robot senses at one control step.

    Attributes:
        t: time [s].
        q_theta: [theta0, theta1, theta2, theta3] carrier attitude and joint angles [rad].
        q_theta_dot: their rates [rad/s].
        wrist_force: force the gripper exerts on the plug, wrist (plug) frame, (fx, fy) [N];
            fy is along the plug axis towards its tip.
        wrist_torque: torque the gripper exerts on the plug about the wrist, counter-clockwise
            positive (the sensor's z) [N·m].
    """

    t: float
    q_theta: np.ndarray
    q_theta_dot: np.ndarray
    wrist_force: np.ndarray
    wrist_torque: float = 0.0


@dataclass
class Reference:
    """What the scenario asks at one control step.

    Attributes:
        X_d, X_d_dot, X_d_ddot: desired [theta0, x_Bt, y_Bt, theta_Bt] and derivatives
            [rad, m, m, rad] (/s, /s²).
        F_yd: desired output force along the task axis n [N] (Liu & Chen 2023, sec. 5).
        axis: n, unit task direction in X coordinates (e.g. [0, 0, -1, 0]: into the hole).
        impedance: "off", "virtual" or "measured".
        holding: the gripper holds the plug (the controller's model includes it).
        stage_index: index of the scenario stage [-].
        tracked: "plug_tip" (B_t, Lt beyond the gripper) or "gripper".
    """

    X_d: np.ndarray
    X_d_dot: np.ndarray
    X_d_ddot: np.ndarray
    F_yd: float
    axis: np.ndarray
    impedance: str
    holding: bool
    stage_index: int
    tracked: str = "plug_tip"


#: The controller's own kinematics and dynamics at one step (Liu & Chen 2023, eq. 3-5, 8-9):
#: X, X_dot, J, J_dot, J_inv, M_theta, c_theta, M_X, c_X, params.
Kinematics = TaskModel


def wrist_wrench_in_X(obs: Observation, theta_Bt: float, tool_length: float) -> np.ndarray:
    """The wrist wrench as a generalized force in X = [theta0, x_Bt, y_Bt, theta_Bt] coordinates [N, N·m]."""
    f = wrist_force_in_carrier(obs.wrist_force, theta_Bt)
    return wrench_in_X(f, obs.wrist_torque, theta_Bt, tool_length)


@njit
def wrench_in_X(f_carrier: np.ndarray, m_wrist: float, theta_Bt: float, tool_length: float) -> np.ndarray:
    """A wrench on the plug (force in the carrier frame [N], counter-clockwise moment about the
    wrist [N·m]) as a generalized force in X coordinates (force at B_t, clockwise moment).

    The moment about B_t conjugate to the clockwise theta_Bt is -(m_z + ((r_wrist - r_Bt) x f)_z),
    r_wrist - r_Bt = -Lt u with u = (sin theta_Bt, cos theta_Bt) the plug axis.
    """
    ux, uy = math.sin(theta_Bt), math.cos(theta_Bt)
    m_B = m_wrist + (-tool_length * ux) * f_carrier[1] - (-tool_length * uy) * f_carrier[0]
    return np.array([0.0, f_carrier[0], f_carrier[1], -m_B])


@njit
def wrist_force_in_carrier(wrist_force: np.ndarray, theta_Bt: float) -> np.ndarray:
    """Rotate a wrist-frame force (fx, fy) into the carrier frame [N] (paper angle convention)."""
    c, s = math.cos(theta_Bt), math.sin(theta_Bt)
    fx, fy = wrist_force[0], wrist_force[1]
    return np.array([c * fx + s * fy, -s * fx + c * fy])


@njit
def compose_kernel(X_d: np.ndarray, X_d_dot: np.ndarray, X_d_ddot: np.ndarray, n: np.ndarray, s: float,
                   s_dot: float, s_ddot: float, X_c: np.ndarray, X_c_dot: np.ndarray,
                   X_c_ddot: np.ndarray) -> None:  # fmt: skip
    """X_c = X_d + n s and its derivatives (Liu & Chen 2023, eq. 6-7 as an admittance)."""
    for i in range(4):
        X_c[i] = X_d[i] + n[i] * s
        X_c_dot[i] = X_d_dot[i] + n[i] * s_dot
        X_c_ddot[i] = X_d_ddot[i] + n[i] * s_ddot


@dataclass
class Admittance:
    """Outer impedance filter along n (Liu & Chen 2023, eq. 6, read as an admittance).

    Attributes:
        M_Bt, B_Bt, K_Bt: impedance inertia [kg], damping [N·s/m], stiffness [N/m] (Table 2).
    """

    M_Bt: float = 5.0
    B_Bt: float = 300.0
    K_Bt: float = 12000.0
    force_integral: float = 0.0
    integral_leak: float = 5.0
    s: float = 0.0
    s_dot: float = 0.0
    s_ddot: float = 0.0
    F_i: float = 0.0

    def reset(self) -> None:
        self.s = self.s_dot = self.s_ddot = self.F_i = 0.0

    def step(self, dt: float, force_error: float, stuck: bool = False) -> None:
        """Advance s by dt [s] under F_yd - F_ref [N] (semi-implicit Euler, stable for these gains).

        ``force_integral`` k_i [1/s] (0 = the paper's law): while ``stuck`` (the plug held by
        static friction, as the controller senses it) F_i += dt k_i (F_yd - F_ref) is added to the
        force error, so the static output force converges to F_yd whatever the stuck offset; once
        sliding, F_i decays at ``integral_leak`` [1/s] (a project extension, docs/controllers.md).
        """
        if self.force_integral > 0.0:
            if stuck:
                self.F_i += dt * self.force_integral * force_error
            else:
                self.F_i -= dt * self.integral_leak * self.F_i
            force_error = force_error + self.F_i
        # Implicit in the stiffness and damping terms: unconditionally stable at any dt.
        a = self.M_Bt / dt**2 + self.B_Bt / dt + self.K_Bt
        s_new = (force_error + self.M_Bt / dt**2 * (self.s + dt * self.s_dot) + self.B_Bt / dt * self.s) / a
        s_dot_new = (s_new - self.s) / dt
        self.s_ddot = (s_dot_new - self.s_dot) / dt
        self.s, self.s_dot = s_new, s_dot_new


@dataclass
class Controller:
    """Base class: kinematics, the impedance outer loop, then the inner law of a subclass.

    Attributes:
        params: the controller's belief of the robot with the plug held (may differ from truth).
        dt: control period [s].
        admittance: the impedance outer loop.
        force_feedforward: add J_Bt^T n F_yd to the torque (a reading of eq. 28).
    """

    params: RobotParams
    dt: float
    admittance: Admittance = field(default_factory=Admittance)
    force_feedforward: bool = False
    name: str = "base"

    def __post_init__(self) -> None:
        self._param_sets = {(h, t): self.params.for_task(h, t) for h in (True, False) for t in ("plug_tip", "gripper")}
        self._models = {key: TaskModel(p) for key, p in self._param_sets.items()}
        self._mode = "off"
        self.X_c = np.zeros(4)
        self.X_c_dot = np.zeros(4)
        self.X_c_ddot = np.zeros(4)
        self.F_meas = 0.0

    # -- interface -------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget all internal state (filters, adaptive weights)."""
        self.admittance.reset()
        self._mode = "off"

    def compute(self, obs: Observation, ref: Reference) -> np.ndarray:
        """Torques tau = [tau0..tau3] [N·m] for this control step."""
        kin = self._models[(ref.holding, ref.tracked)].update(obs.q_theta, obs.q_theta_dot)
        th = float(kin.X[3])
        c, s = math.cos(th), math.sin(th)
        fx, fy = float(obs.wrist_force[0]), float(obs.wrist_force[1])
        n = ref.axis
        # Wrist force in the carrier frame (wrist_force_in_carrier), along n.
        self.F_meas = (c * fx + s * fy) * float(n[1]) + (-s * fx + c * fy) * float(n[2])
        self._outer(ref, kin)
        tau_X = self.law(obs, ref, kin)
        if self.force_feedforward and ref.impedance != "off":
            tau_X = tau_X + ref.axis * ref.F_yd
        return kin.J.T @ tau_X

    def state(self) -> dict[str, float | np.ndarray]:
        """Internal state for logging."""
        return {"s": self.admittance.s, "F_i": self.admittance.F_i, "F_meas": self.F_meas}

    # -- pieces ----------------------------------------------------------------------------
    def _outer(self, ref: Reference, kin: Kinematics) -> None:
        mode = ref.impedance
        if mode != self._mode:
            if mode not in IMPEDANCE_MODES:
                raise ValueError(f"unknown impedance mode {mode!r}; valid: {', '.join(IMPEDANCE_MODES)}")
            self.admittance.reset()
            self._mode = mode
        if mode == "off":
            s = sd = sdd = 0.0
        else:
            f_ref = self.F_meas if mode == "measured" else 0.0
            # Stuck, as the robot senses it: pushing (wrist force along n) yet not moving along n.
            n, v = ref.axis, kin.X_dot
            speed = float(n[0] * v[0] + n[1] * v[1] + n[2] * v[2] + n[3] * v[3])
            stuck = abs(self.F_meas) > STUCK_FORCE_N and abs(speed) < STUCK_SPEED_M_S
            a = self.admittance
            a.step(self.dt, ref.F_yd - f_ref, stuck)
            s, sd, sdd = a.s, a.s_dot, a.s_ddot
        compose_kernel(ref.X_d, ref.X_d_dot, ref.X_d_ddot, ref.axis, s, sd, sdd, self.X_c, self.X_c_dot, self.X_c_ddot)

    def law(self, obs: Observation, ref: Reference, kin: Kinematics) -> np.ndarray:
        """Inner law: the task-space force tau_X [N, N·m] tracking X_c."""
        raise NotImplementedError
