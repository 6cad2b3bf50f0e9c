"""The controller's own model of the robot: parameters, kinematics, dynamics. No MuJoCo here."""

from .dynamics import (
    ReducedDynamics,
    ReducedModel,
    base_velocity,
    bias,
    coriolis_matrix,
    mass_matrix,
    mass_matrix_derivative,
    payload_motion,
    reduced_dynamics,
)
from .kinematics import (
    plug_jacobian,
    plug_jacobian_dot,
    plug_jacobian_inverse,
    plug_kinematics,
    plug_pose,
    task_space_coriolis,
)
from .params import TABLE1, BodyParams, RobotParams
from .task import TaskModel

__all__ = [
    "TABLE1",
    "BodyParams",
    "RobotParams",
    "TaskModel",
    "ReducedDynamics",
    "ReducedModel",
    "base_velocity",
    "bias",
    "coriolis_matrix",
    "mass_matrix",
    "mass_matrix_derivative",
    "payload_motion",
    "plug_jacobian",
    "plug_jacobian_dot",
    "plug_jacobian_inverse",
    "plug_kinematics",
    "plug_pose",
    "reduced_dynamics",
    "task_space_coriolis",
]
