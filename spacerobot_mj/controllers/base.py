"""The base class of the bundled controllers: their model, the impedance outer loop, then an inner law.

A user's controller need not inherit it (the protocol is :mod:`spacerobot_mj.controllers.interface`).

Impedance (Liu & Chen 2023, eq. 6-7) is read as an outer admittance filter along the task axis n
(docs/controllers.md): M_Bt s_ddot + B_Bt s_dot + K_Bt s = F_yd - F_ref, X_c = X_d + n s, with
F_ref = 0 ("virtual", the paper's reading, whose offset F_yd / K_Bt is its 8e-4 m) or
F_ref = F_meas ("measured", the wrist sensor). The inner law tracks X_c.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..model import TaskModel
from ..model._jit import njit
from ..model.impedance import admittance_step
from ..model.kinematics import SINGULAR, row_norms_kernel
from ..model.params import RobotParams
from ..model.task import task_model_kernel
from .interface import Observation, Reference

__all__ = [
    "Kinematics",
    "Admittance",
    "ImpedanceController",
    "IMPEDANCE",
    "admittance_kernel",
    "impedance_kernel",
    "wrist_force_along_rows",
    "wrench_in_X",
    "wrist_force_in_carrier",
]

IMPEDANCE_MODES = ("off", "virtual", "measured")
STUCK_FORCE_N = 1.0  # wrist force along n above which the plug is taken to be in contact [N]
STUCK_SPEED_M_S = 5e-4  # plug speed along n below which it is taken to be stuck [m/s]


#: The controller's own kinematics and dynamics at one step (Liu & Chen 2023, eq. 3-5, 8-9):
#: X, X_dot, J, J_dot, J_inv, M_theta, c_theta, M_X, c_X, params.
Kinematics = TaskModel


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
def wrist_force_along_rows(fw: np.ndarray, theta_Bt: np.ndarray, n: np.ndarray, out: np.ndarray) -> None:
    """Row by row: the wrist force (fx, fy) in the carrier frame (:func:`wrist_force_in_carrier`) along n [N]."""
    for r in range(fw.shape[0]):
        f = wrist_force_in_carrier(fw[r], theta_Bt[r])
        out[r] = f[0] * n[r, 1] + f[1] * n[r, 2]


_F = np.float64
#: The impedance outer loop's record (one per :class:`Admittance`): its gains, the controller's period and mode,
#: the filter state, and the compliant reference it hands the inner law. Every view derives from it.
IMPEDANCE = np.dtype(
    [
        ("M_Bt", _F),  # impedance inertia [kg] (eq. 6, Table 2)
        ("B_Bt", _F),  # damping [N·s/m]
        ("K_Bt", _F),  # stiffness [N/m]
        ("k_i", _F),  # static-force integral gain [1/s] (0: the paper's law)
        ("leak", _F),  # decay of that integral while sliding [1/s]
        ("dt", _F),  # control period [s] (set by the controller's reset)
        ("mode", np.int64),  # index in IMPEDANCE_MODES: 0 off, 1 virtual (F_ref = 0), 2 measured (F_ref = F_meas)
        ("x", _F, (4,)),  # the state [s [m], s_dot [m/s], s_ddot [m/s²], F_i [N]]
        ("n", _F, (4,)),  # this step's task axis n [-]
        ("F_yd", _F),  # this step's desired force along n [N]
        ("X_c", _F, (4,)),  # X_c = X_d + n s (eq. 7) [rad, m, m, rad]
        ("X_c_dot", _F, (4,)),
        ("X_c_ddot", _F, (4,)),
    ]
)
#: Admittance field -> IMPEDANCE field.
_GAINS = {"M_Bt": "M_Bt", "B_Bt": "B_Bt", "K_Bt": "K_Bt", "force_integral": "k_i", "integral_leak": "leak"}


@dataclass
class Admittance:
    """Outer impedance filter along n (Liu & Chen 2023, eq. 6, read as an admittance).

    Attributes:
        M_Bt, B_Bt, K_Bt: impedance inertia [kg], damping [N·s/m], stiffness [N/m] (Table 2).
        force_integral: k_i [1/s] of the static-force integral (0 = the paper's law).
        integral_leak: decay rate of that integral while sliding [1/s].
        x: the state [s [m], s_dot [m/s], s_ddot [m/s²], F_i [N]] (also as the properties s, s_dot, s_ddot, F_i).
        rec: all of it as one :data:`IMPEDANCE` record (the compiled kernels' view; kept in step with the fields).
    """

    M_Bt: float = 5.0
    B_Bt: float = 300.0
    K_Bt: float = 12000.0
    force_integral: float = 0.0
    integral_leak: float = 5.0
    x: np.ndarray = field(default_factory=lambda: np.zeros(4))
    rec: np.ndarray = field(init=False, repr=False, compare=False)

    s = property(lambda self: float(self.x[0]))
    s_dot = property(lambda self: float(self.x[1]))
    s_ddot = property(lambda self: float(self.x[2]))
    F_i = property(lambda self: float(self.x[3]))

    def __post_init__(self) -> None:
        object.__setattr__(self, "rec", np.zeros(1, dtype=IMPEDANCE))
        for name in (*_GAINS, "x"):
            setattr(self, name, getattr(self, name))

    def __setattr__(self, name: str, value: object) -> None:
        rec = self.__dict__.get("rec")
        if rec is not None and name == "x":
            rec["x"] = value
            value = rec["x"][0]  # x stays a view of the record
        object.__setattr__(self, name, value)
        if rec is not None and name in _GAINS:
            rec[_GAINS[name]] = value

    def reset(self) -> None:
        self.x[:] = 0.0


@njit
def admittance_kernel(imp: np.ndarray, e_F: float, stuck: bool) -> None:
    """One step of M_Bt s_ddot + B_Bt s_dot + K_Bt s = e_F (Liu & Chen 2023, eq. 6), e_F = F_yd - F_ref, on the
    state x = [s, s_dot, s_ddot, F_i] of ``imp`` (:data:`IMPEDANCE`): :func:`spacerobot_mj.model.impedance.
    admittance_step`, the discretisation the testbed's own reference steps too."""
    a = imp[0]
    admittance_step(a.x, a.dt, a.M_Bt, a.B_Bt, a.K_Bt, a.k_i, a.leak, e_F, stuck)


@njit
def impedance_kernel(imp: np.ndarray, kin: np.ndarray, fw: np.ndarray, X_d: np.ndarray, X_d_dot: np.ndarray,
                     X_d_ddot: np.ndarray, n: np.ndarray, F_yd: float) -> float:  # fmt: skip
    """The impedance outer loop (Liu & Chen 2023, eq. 6-7, as an admittance) into ``imp`` (:data:`IMPEDANCE`):
    X_c, X_c_dot, X_c_ddot (and the step's n, F_yd) from the reference X_d.. and the wrist force ``fw`` (wrist
    frame, [N]); ``kin``: the controller's model at this state (LAYOUT). Returns F_meas, the wrist force along n.
    """
    a, k = imp[0], kin[0]
    a.n[:] = n
    a.F_yd = F_yd
    f = wrist_force_in_carrier(fw, k.X[3])
    F_meas = f[0] * n[1] + f[1] * n[2]
    s = s_dot = s_ddot = 0.0
    if a.mode != 0:
        F_ref = F_meas if a.mode == 2 else 0.0
        # Stuck, as the robot senses it: pushing (wrist force along n) yet not moving along n.
        speed = n[0] * k.X_dot[0] + n[1] * k.X_dot[1] + n[2] * k.X_dot[2] + n[3] * k.X_dot[3]
        stuck = abs(F_meas) > STUCK_FORCE_N and abs(speed) < STUCK_SPEED_M_S
        admittance_kernel(imp, F_yd - F_ref, stuck)
        s, s_dot, s_ddot = a.x[0], a.x[1], a.x[2]
    # Liu & Chen 2023, eq. 7 as an admittance: the compliant reference X_c = X_d + n s, and its derivatives.
    a.X_c[:] = X_d + n * s
    a.X_c_dot[:] = X_d_dot + n * s_dot
    a.X_c_ddot[:] = X_d_ddot + n * s_ddot
    return F_meas


@dataclass
class ImpedanceController:
    """Base class of the bundled controllers: kinematics, the impedance outer loop, then the inner law of a subclass.

    Constructed from options alone; :meth:`reset` gives it the parameters it believes and the control period
    (the controller protocol, docs/controllers.md).

    Attributes:
        params: the controller's belief of the robot with the plug held (may differ from truth); set by reset.
        dt: control period [s]; set by reset.
        admittance: the impedance outer loop (an :class:`Admittance` or a table of its fields).
        force_feedforward: add J_Bt^T n F_yd to the torque (a reading of eq. 28).

    ``X_c``, ``X_c_dot``, ``X_c_ddot`` (and a subclass's ``S``, ``f_hat``, and every array of ``kin``) are views
    of preallocated records that the compiled kernels overwrite each step: copy one to keep it, and write
    into it (``X_c[:] = ...``) rather than rebinding the name, or the kernels stop seeing it. A subclass's
    gains are copied into its record at construction and at :meth:`reset`.
    """

    params: RobotParams | None = None
    dt: float | None = None
    admittance: Admittance = field(default_factory=Admittance)
    force_feedforward: bool = False
    name: str = "base"

    def __post_init__(self) -> None:
        if isinstance(self.admittance, dict):
            self.admittance = _admittance_from(self.admittance)
        self._models: dict[tuple[bool, str], TaskModel] = {}
        self._mode = "off"
        imp = self.admittance.rec
        imp["dt"] = self.dt if self.dt is not None else float("nan")
        self.X_c, self.X_c_dot, self.X_c_ddot = imp["X_c"][0], imp["X_c_dot"][0], imp["X_c_ddot"][0]
        self.F_meas = 0.0
        if self.params is not None:
            self._build()

    def _build(self) -> None:
        """The TaskModels of the four (holding, tracked) parameter sets of :attr:`params`."""
        assert self.params is not None
        self._models = {
            (h, t): TaskModel(self.params.for_task(h, t)) for h in (True, False) for t in ("plug_tip", "gripper")
        }

    # -- the protocol --------------------------------------------------------------------------
    def reset(self, belief: RobotParams | None = None, dt: float | None = None) -> None:
        """Take the believed parameters [RobotParams] and the control period [s] (if given); forget all
        internal state (filters, adaptive weights)."""
        if dt is not None:
            self.dt = float(dt)
            self.admittance.rec["dt"] = self.dt
        if belief is not None and belief is not self.params:
            self.params = belief
            self._build()
        self.admittance.reset()
        self._mode = "off"
        self.admittance.rec["mode"] = 0

    def compute(self, obs: Observation, ref: Reference) -> np.ndarray:
        """Torques tau = [tau0..tau3] [N·m] for this control step."""
        try:
            kin = self._models[(ref.holding, ref.tracked)]
        except KeyError:
            raise RuntimeError(f"{self.name}: reset(belief, dt) was not called before compute") from None
        mode = ref.impedance
        if mode != self._mode:
            if mode not in IMPEDANCE_MODES:
                raise ValueError(f"unknown impedance mode {mode!r}; valid: {', '.join(IMPEDANCE_MODES)}")
            self.admittance.reset()
            self._mode = mode
            self.admittance.rec["mode"] = IMPEDANCE_MODES.index(mode)
        if task_model_kernel(kin.packed, obs.q_theta, obs.q_theta_dot, kin.buf) == 0.0:
            raise np.linalg.LinAlgError(SINGULAR)
        self.F_meas = impedance_kernel(self.admittance.rec, kin.buf, obs.wrist_force, ref.X_d, ref.X_d_dot,
                                       ref.X_d_ddot, ref.axis, ref.F_yd)  # fmt: skip
        return self.torque(obs, ref, kin)

    def state(self) -> dict[str, float | np.ndarray]:
        """Logged every step (docs/controllers.md): X_c, the impedance gains it declares (the testbed integrates its
        own reference from them), s, F_i, F_meas (the wrist force along n as the controller sees it) and a
        subclass's own."""
        a = self.admittance
        return {
            "X_c": self.X_c,
            "M_Bt": a.M_Bt,
            "B_Bt": a.B_Bt,
            "K_Bt": a.K_Bt,
            "force_integral": a.force_integral,
            "integral_leak": a.integral_leak,
            "s": float(a.x[0]),
            "F_i": float(a.x[3]),
            "F_meas": self.F_meas,
        }

    # -- for subclasses ------------------------------------------------------------------------
    def _weight_norms(self) -> np.ndarray:
        """||W_hat_i|| per channel of the subclass's network, into one buffer reused each step (state() values are
        copied by the recorder at once)."""
        W = self.network.W_hat  # type: ignore[attr-defined]
        buf = self.__dict__.get("_W_norm_buf")
        if buf is None or buf.shape[0] != W.shape[0]:
            buf = self.__dict__["_W_norm_buf"] = np.zeros(W.shape[0])
        row_norms_kernel(W, buf)
        return buf

    def torque(self, obs: Observation, ref: Reference, kin: Kinematics) -> np.ndarray:
        """tau_theta = J_Bt^T tau_X (Liu & Chen 2023, eq. 9) from the inner law, plus the eq. 28 feedforward."""
        tau_X = self.law(obs, ref, kin)
        if self.force_feedforward and ref.impedance != "off":
            tau_X = tau_X + ref.axis * ref.F_yd
        return kin.J.T @ tau_X

    def law(self, obs: Observation, ref: Reference, kin: Kinematics) -> np.ndarray:
        """Inner law: the task-space force tau_X [N, N·m] tracking X_c."""
        raise NotImplementedError


def _admittance_from(options: dict) -> Admittance:
    """An :class:`Admittance` from a table of its fields (unknown keys: a one-line error naming the valid)."""
    valid = tuple(_GAINS)
    bad = [k for k in options if k not in valid]
    if bad:
        raise ValueError(f"admittance: unknown option {bad[0]!r}; valid: {', '.join(valid)}")
    for k, v in options.items():
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ValueError(f"admittance.{k}: expected a number, got {type(v).__name__} {v!r}")
    gains: dict[str, Any] = {k: float(v) for k, v in options.items()}
    return Admittance(**gains)
