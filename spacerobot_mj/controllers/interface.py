"""The controller protocol: what the run loop gives a controller and what it takes back.

A controller is any object with ``compute(obs, ref) -> tau`` (docs/controllers.md). Nothing else is
required and nothing else is read from it: ``reset(belief, dt)`` and ``state()`` are used when present.
It sees only what a real robot senses (:class:`Observation`) and what the mission asks
(:class:`Reference`); never MuJoCo, contacts, the carrier position or (unless it declares
``needs_truth``) the true parameters.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["Observation", "Reference", "Controller", "STATE_KEYS"]


@dataclass
class Observation:
    """What the robot senses at one control step (valid during ``compute``; copy what you keep).

    Attributes:
        t: time since the start of the run [s].
        q_theta: [theta0, theta1, theta2, theta3]: carrier attitude and joint angles [rad]
            (clockwise positive, Liu & Chen 2023, eq. 4).
        q_theta_dot: their rates [rad/s].
        wrist_force: force the gripper exerts on the plug in the wrist (plug) frame, (fx, fy) [N];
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
    """What the scenario asks at one control step (valid during ``compute``; its arrays are read-only).

    Attributes:
        X_d, X_d_dot, X_d_ddot: desired task pose X = [theta0, x_Bt, y_Bt, theta_Bt] and its
            derivatives [rad, m, m, rad] (/s, /s²); x, y of B_t from O1 in the carrier frame
            (Liu & Chen 2023, eq. 4).
        F_yd: desired output force along the task axis n [N] (Liu & Chen 2023, sec. 5).
        axis: n, unit task direction in X coordinates (e.g. [0, 0, -1, 0]: into the hole).
        impedance: "off", "virtual" (F_ref = 0, the paper's eq. 6) or "measured" (F_ref = F_meas).
        holding: the gripper holds the plug (a model should include it).
        stage_index: index of the scenario stage [-].
        tracked: "plug_tip" (B_t, Lt beyond the gripper) or "gripper".
        stage: the stage's name.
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
    stage: str = ""


#: Names in ``state()`` that the loop and the metrics understand (all optional; docs/controllers.md).
STATE_KEYS = {
    "M_Bt": "impedance inertia [kg] (Liu & Chen 2023, eq. 6) you declare: the testbed integrates its own compliant "
    "reference X_c from your declared gains and the sensed force, and judges the spec against it; the virtual "
    "force of eq. 6",
    "B_Bt": "impedance damping [N·s/m] (eq. 6): as M_Bt",
    "K_Bt": "impedance stiffness [N/m] (eq. 6): as M_Bt. None of the three declared: the reference is X_d",
    "force_integral": "k_i [1/s] of the static-force integral of the project's admittance (docs/controllers.md), if "
    "you use it: as M_Bt",
    "integral_leak": "its decay while sliding [1/s]: as force_integral",
    "X_c": "your own compliant reference (4) [rad, m, m, rad]: compared with the testbed's (metrics.json reports "
    "where they disagree), plots, /state (its ``X_c_reported``; /state ``X_c`` is the testbed's)",
    "V": "a Lyapunov function value [controller-specific]: plots, /state",
    "W_norm": "norms of adaptive weight blocks [-]: plots, /state",
}


@runtime_checkable
class Controller(Protocol):
    """The one required method. Optional, used when present:

    - ``reset(belief: RobotParams, dt: float) -> None``: called once before the first step with the
      believed parameters (the true ones only for a controller whose class or factory has
      ``needs_truth = True``) and the control period [s];
    - ``state() -> Mapping[str, float | np.ndarray]``: called after every ``compute``; each key is
      recorded as the trajectory channel ``controller.<key>`` (fixed shape per key). The names of
      :data:`STATE_KEYS` feed the spec check, the virtual force and the plots. Values are copied at once, so
      they may be views of buffers the controller rewrites in place; returning the *same* view objects every
      step (and plain numbers) lets the recorder copy each buffer once per step (:mod:`spacerobot_mj.core.state_log`).
    """

    def compute(self, obs: Observation, ref: Reference) -> np.ndarray:
        """The four actuator torques [tau0, tau1, tau2, tau3] [N·m] for this control step."""
        ...
