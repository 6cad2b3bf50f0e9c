"""Selective compliance about the plug's tip: lateral and rotational admittance where the contact needs it.

The paper's impedance (Liu & Chen 2023, eq. 6-7) acts along the task axis n only: the insertion axis tracks the
desired force F_yd. Across n the bundled model-based law is stiff, and because it feeds the sensed wrist wrench
forward it also cancels the contact's lateral force and moment: a plug that lands on a chamfer off the hole's axis
is held at the believed x until the normal force, and with it the friction, reaches the force limit
(docs/jamming.md, section 7). This outer loop adds, in the two channels across n, an admittance with zero desired
lateral force and zero desired moment about the plug's nose (docs/controllers.md, "Selective compliance about the
tip"). With s = (s_x, s_phi), a translation along the carrier's x and a rotation about P = B_t - L_c u (u = (sin
theta_Bt, cos theta_Bt) the plug's axis, Liu & Chen 2023, eq. 4; L_c the nose radius):

    G = [(0, 1, 0, 0), (0, L_c cos theta_Bt, -L_c sin theta_Bt, 1)]   (the columns: dX/ds),
    F = G^T W                                                        (virtual work),
    M_c s'' + B s' + K s = F_d - F = -F,
    X_c = X_d + n s_n + G s   (and its derivatives; s_n the axial admittance of eq. 6-7),

W the sensed contact wrench as a generalized force in X (the force the gripper exerts on the plug at B_t, in the
carrier frame, and its clockwise moment about B_t): the same wrench the inner law feeds forward. The inner law
tracks X_c and cancels W, so what the contact meets is the admittance: the chamfer's lateral force moves the plug
sideways, the walls' couple turns it about its nose, and the insertion axis keeps the paper's force tracking.

*Selection.* The law is off (s = 0, X_c = X_d across n: the stiff law, bit for bit) until, in an impedance stage,
F through a 10 Hz first-order low-pass exceeds a threshold: |F_x| > ``F_on`` or |M_P| > ``M_on``. From that step on
it stays on until the impedance is switched off. In free space and in the paper's pad hole (5.1-5.3, where the pads
clamp the plug from both sides) the threshold is not reached; a clearance-hole contact off the axis reaches it
within a few tens of milliseconds, and the low-pass keeps a vibration or an impact from switching it on.

Integrated implicitly at the control period, as the axial admittance (:func:`~.base.admittance_kernel`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model._jit import njit

__all__ = ["TIP_COMPLIANCE", "TipCompliance", "tip_compliance_kernel", "COMPLIANT_CHANNELS"]

#: The channels of X the compliance moves: x_Bt (the translation, and the rotation about P) and theta_Bt.
COMPLIANT_CHANNELS = (1, 3)
_F = np.float64

#: The record of the compliance outer loop: its gains (one entry per compliant channel, x then theta), the
#: selection thresholds, the control period, and its state.
TIP_COMPLIANCE = np.dtype(
    [
        ("M", _F, (2,)),  # admittance inertia: x [kg], theta [kg·m²]
        ("B", _F, (2,)),  # damping: x [N·s/m], theta [N·m·s/rad]
        ("K", _F, (2,)),  # stiffness: x [N/m], theta [N·m/rad]
        ("L_c", _F),  # the rotation's centre P lies L_c behind B_t on the plug axis [m]
        ("F_on", _F),  # |F_x| (low-passed) above which the law switches on [N]
        ("M_on", _F),  # |M_P| (low-passed) above which the law switches on [N·m]
        ("a_det", _F),  # the detection low-pass coefficient, dt / (dt + 1 / (2 pi f_det)) [-]
        ("F_det", _F, (2,)),  # the low-passed generalized forces [F_x [N], M_P [N·m]] the switch looks at
        ("dt", _F),  # control period [s]
        ("model_inertia", np.bool_),  # M_c = G^T M_X G (the robot's own inertia), else diag(M)
        ("enabled", np.bool_),  # the law may switch on at all
        ("active", np.bool_),  # it is on (since the threshold was crossed in this impedance phase)
        ("x", _F, (3, 2)),  # state: rows s, s_dot, s_ddot; columns s_x [m, m/s, m/s²], s_phi [rad, /s, /s²]
    ]
)


@dataclass
class TipCompliance:
    """Lateral and rotational compliance about the tip (module docstring; docs/controllers.md).

    Attributes:
        B_x, K_x: lateral admittance damping [N·s/m], stiffness [N/m].
        B_theta, K_theta: rotational admittance about P: damping [N·m·s/rad], stiffness [N·m/rad].
        model_inertia: the admittance's inertia is the robot's own task inertia in the two channels, G^T M_X G
            (no inertia shaping); else diag(M_x, M_theta).
        M_x, M_theta: the inertia when not ``model_inertia`` [kg], [kg·m²].
        centre_m: the rotation's centre P lies this far behind B_t on the plug's axis [m]: the centre of the
            plug's round nose (its radius, 10 mm), where the normal force of a chamfer or wall on the nose passes
            through and so turns nothing; 0 for a sharp-cornered plug (the tip itself).
        F_on: sensed lateral contact force that switches the law on [N].
        M_on: sensed moment about P that switches the law on [N·m].
        detect_hz: the switch looks at F_x and M_P through a first-order low-pass of this cut-off [Hz]: a contact that
            pushes the plug sideways lasts, a vibration or an impact does not.
        enabled: False keeps X_c = X_d across n always (the stiff law).
        rec: all of it as one :data:`TIP_COMPLIANCE` record (the kernel's view; kept in step with the fields).
    """

    B_x: float = 300.0
    K_x: float = 300.0
    B_theta: float = 1.0
    K_theta: float = 1.0
    model_inertia: bool = False
    M_x: float = 1.0
    M_theta: float = 0.03
    centre_m: float = 0.01
    F_on: float = 3.0
    M_on: float = 0.15
    detect_hz: float = 10.0
    enabled: bool = True
    rec: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for k in ("M_x", "B_x", "K_x", "M_theta", "B_theta", "K_theta", "centre_m", "F_on", "M_on", "detect_hz"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v) or v < 0.0:
                raise ValueError(f"compliance.{k}: expected a finite number >= 0, got {v!r}")
            object.__setattr__(self, k, float(v))
        if self.M_x + self.B_x + self.K_x <= 0.0 or self.M_theta + self.B_theta + self.K_theta <= 0.0:
            raise ValueError("compliance: each channel needs some inertia, damping or stiffness")
        object.__setattr__(self, "rec", np.zeros(1, dtype=TIP_COMPLIANCE))
        self.rec["dt"] = float("nan")
        self.pack()

    def set_dt(self, dt: float) -> None:
        """The control period [s] (at the controller's reset)."""
        self.rec["dt"] = dt
        f = self.detect_hz
        self.rec["a_det"] = dt / (dt + 1.0 / (2.0 * math.pi * f)) if f > 0.0 and math.isfinite(dt) else 1.0

    def pack(self) -> None:
        """Copy the gains into the record (at construction and at the controller's reset)."""
        r = self.rec
        r["M"] = (self.M_x, self.M_theta)
        r["B"] = (self.B_x, self.B_theta)
        r["K"] = (self.K_x, self.K_theta)
        r["L_c"], r["F_on"], r["M_on"], r["enabled"] = self.centre_m, self.F_on, self.M_on, self.enabled
        r["model_inertia"] = self.model_inertia

    def reset(self) -> None:
        """Off, at rest."""
        self.rec["active"] = False
        self.rec["x"] = 0.0
        self.rec["F_det"] = 0.0

    @property
    def active(self) -> bool:
        """True while the law is on (switched on in this impedance phase)."""
        return bool(self.rec["active"][0])

    @property
    def s(self) -> np.ndarray:
        """[s_x [m], s_phi [rad]]: X_c - X_d = G s across n (a view)."""
        return self.rec["x"][0][0]

    def gains(self) -> np.ndarray:
        """[[M_x, B_x, K_x], [M_theta, B_theta, K_theta]] of the law while it is on."""
        return np.array([[self.M_x, self.B_x, self.K_x], [self.M_theta, self.B_theta, self.K_theta]])


@njit
def tip_compliance_kernel(comp: np.ndarray, imp: np.ndarray, kin: np.ndarray, W: np.ndarray) -> None:
    """One step of the selective compliance about the tip on ``comp`` (:data:`TIP_COMPLIANCE`), added to the
    compliant reference of ``imp`` (:data:`~.base.IMPEDANCE`, as the axial outer loop of Liu & Chen 2023, eq. 6-7
    left it). ``W`` [N, N·m]: the sensed contact wrench in X (what the inner law feeds forward); ``kin``: the
    controller's model at this state (LAYOUT), for its task inertia M_X (eq. 9).

    Coordinates s = (s_x, s_phi): a translation along the carrier's x and a rotation about P = B_t - L_c u (u = (sin
    theta, cos theta) the plug's axis, Liu & Chen 2023, eq. 4; theta the reference's theta_Bt); X_c += G s with the
    columns G_x = (0, 1, 0, 0) and G_phi = (0, L_c cos theta, -L_c sin theta, 1). Generalized forces by virtual
    work, F = G^T W (F_x = W_x, M_P = W_theta + L_c (W_x cos theta - W_y sin theta)). The law:
    M_c s'' + B s' + K s = -F (zero desired lateral force and moment about P), B and K diagonal, and M_c = G^T M_X G,
    the robot's own inertia in these coordinates (``model_inertia``; else diag(M_x, M_theta)). Implicit at the
    control period; the same G maps s', s'' into X_c_dot, X_c_ddot (theta_Bt,d is constant within every bundled stage).

    Off while the impedance is off or the law is disabled (state reset, X_c untouched); in an impedance stage it
    switches on at the first step with |F_x,f| > F_on or |M_P,f| > M_on, F_f the generalized forces through a
    first-order low-pass (F_f += a_det (F - F_f), from zero at the stage's start), and stays on. Only for a task
    axis n along y (n_x = n_theta = 0), so the two channels are those across it.
    """
    c, a, k = comp[0], imp[0], kin[0]
    if a.mode == 0 or not c.enabled or a.n[1] != 0.0 or a.n[3] != 0.0:
        if c.active or c.x[0, 0] != 0.0 or c.x[0, 1] != 0.0 or c.F_det[0] != 0.0 or c.F_det[1] != 0.0:
            c.active = False
            c.x[:, :] = 0.0
            c.F_det[:] = 0.0
        return
    th = a.X_c[3]
    gx, gy = c.L_c * math.cos(th), -c.L_c * math.sin(th)  # d B_t / d phi about P
    F0 = W[1]
    F1 = W[3] + gx * W[1] + gy * W[2]  # M_P by virtual work
    if not c.active:
        c.F_det[0] += c.a_det * (F0 - c.F_det[0])
        c.F_det[1] += c.a_det * (F1 - c.F_det[1])
        if abs(c.F_det[0]) > c.F_on or abs(c.F_det[1]) > c.M_on:
            c.active = True
        else:
            return
    if c.model_inertia:  # M_c = G^T M_X G over the channels (x, y, theta) of X
        M = k.M_X
        m00 = M[1, 1]
        m01 = M[1, 1] * gx + M[1, 2] * gy + M[1, 3]
        m11 = (gx * gx * M[1, 1] + gy * gy * M[2, 2] + M[3, 3] + 2.0 * gx * gy * M[1, 2] + 2.0 * gx * M[1, 3]
               + 2.0 * gy * M[2, 3])  # fmt: skip
    else:
        m00, m01, m11 = c.M[0], 0.0, c.M[1]
    dt = c.dt
    s0, s1, v0, v1 = c.x[0, 0], c.x[0, 1], c.x[1, 0], c.x[1, 1]
    # Implicit step: (M_c/dt² + B/dt + K) s_new = -F + M_c/dt² (s + dt s') + B/dt s, a 2x2 system.
    r0 = -F0 + (m00 * (s0 + dt * v0) + m01 * (s1 + dt * v1)) / dt**2 + c.B[0] / dt * s0
    r1 = -F1 + (m01 * (s0 + dt * v0) + m11 * (s1 + dt * v1)) / dt**2 + c.B[1] / dt * s1
    a00 = m00 / dt**2 + c.B[0] / dt + c.K[0]
    a11 = m11 / dt**2 + c.B[1] / dt + c.K[1]
    a01 = m01 / dt**2
    det = a00 * a11 - a01 * a01
    n0 = (a11 * r0 - a01 * r1) / det
    n1 = (a00 * r1 - a01 * r0) / det
    for j, s_new in ((0, n0), (1, n1)):
        s_dot_new = (s_new - c.x[0, j]) / dt
        c.x[2, j] = (s_dot_new - c.x[1, j]) / dt
        c.x[0, j] = s_new
        c.x[1, j] = s_dot_new
    for r in range(3):
        X = a.X_c if r == 0 else (a.X_c_dot if r == 1 else a.X_c_ddot)
        X[1] += c.x[r, 0] + gx * c.x[r, 1]
        X[2] += gy * c.x[r, 1]
        X[3] += c.x[r, 1]
