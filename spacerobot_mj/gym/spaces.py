"""What the agent sees and what it does: the observation layout and the three action modes.

The observation holds only what a controller may see (the controller package's boundary): the sensed joints and
attitude, the wrist wrench (with the scenario's sensor noise), and the mission's reference at this step. No ground
truth: no carrier position, no contact force, no plug depth. The rows, in order (:data:`OBSERVATION`):

=============  ====  ==========================  ==========================================
name           size  unit                        bound (a physical envelope, not a clip)
=============  ====  ==========================  ==========================================
t              1     [s]                         0 .. duration_s
q_theta        4     [rad]                       ±4 pi (theta0, theta1..theta3, clockwise)
q_theta_dot    4     [rad/s]                     ±100
wrist_force    2     [N]                         ±1000 (fx, fy in the wrist/plug frame)
wrist_torque   1     [N·m]                       ±1000
X_d            4     [rad, m, m, rad]            ±10 (desired task pose, Liu & Chen 2023, eq. 4)
X_d_dot        4     [rad/s, m/s, m/s, rad/s]    ±10
F_yd           1     [N]                         ±1000 (desired force along the task axis n)
stage          1     [-]                         0 .. number of stages - 1 (the stage index)
=============  ====  ==========================  ==========================================

Actions are normalised to [-1, 1] (:data:`ACTION_MODES`); a step clips them to the box:

- ``residual`` (4): torques added to the base controller's, ``a * residual_scale * tau_max`` [N·m]
  (tau_max = the MJCF ctrlrange, 100, 100, 100, 50 N·m). Zero action: the CLI run, bit for bit.
- ``torque`` (4): the joint torques themselves, ``a * tau_max`` [N·m]; the base controller still runs (its
  compliant reference X_c feeds the reward and the recorded channels) but its torque is dropped.
- ``impedance`` (2): the base controller's admittance gains this step, ``K_Bt = K_Bt0 * gain_range**a[0]``,
  ``B_Bt = B_Bt0 * gain_range**a[1]`` (the bundled controllers' :class:`~spacerobot_mj.controllers.base.Admittance`,
  Liu & Chen 2023, eq. 6); zero action: the configured gains, the CLI run bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["ACTION_MODES", "OBSERVATION", "observation_bounds", "observation_slices"]

#: (name, size, unit, bound) of each observation block, in order; bound None: set from the scenario.
OBSERVATION: tuple[tuple[str, int, str, float | None], ...] = (
    ("t", 1, "s", None),
    ("q_theta", 4, "rad", 4 * math.pi),
    ("q_theta_dot", 4, "rad/s", 100.0),
    ("wrist_force", 2, "N", 1000.0),
    ("wrist_torque", 1, "N·m", 1000.0),
    ("X_d", 4, "rad, m, m, rad", 10.0),
    ("X_d_dot", 4, "rad/s, m/s, m/s, rad/s", 10.0),
    ("F_yd", 1, "N", 1000.0),
    ("stage", 1, "-", None),
)

#: action mode -> (size, what a = 1 means)
ACTION_MODES = {
    "residual": (4, "residual_scale * tau_max [N·m] added to the base controller's torque"),
    "torque": (4, "tau_max [N·m], the base controller's torque dropped"),
    "impedance": (2, "K_Bt and B_Bt multiplied by gain_range"),
}


def observation_slices() -> dict[str, slice]:
    """Name -> its slice of the observation vector."""
    out, i = {}, 0
    for name, size, _, _ in OBSERVATION:
        out[name] = slice(i, i + size)
        i += size
    return out


def observation_bounds(duration_s: float, n_stages: int) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation box of a scenario [units of :data:`OBSERVATION`]."""
    low, high = [], []
    for name, size, _, bound in OBSERVATION:
        if name == "t":
            lo, hi = 0.0, float(duration_s)
        elif name == "stage":
            lo, hi = 0.0, float(max(n_stages - 1, 1))
        else:
            assert bound is not None
            lo, hi = -bound, bound
        low += [lo] * size
        high += [hi] * size
    return np.array(low), np.array(high)
