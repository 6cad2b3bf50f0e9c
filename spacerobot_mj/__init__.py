"""spacerobot-mj: a MuJoCo ground-truth testbed for on-orbit insertion and extraction by a
free-floating space robot (Liu & Chen, Aerospace 2023, 10, 466).

The controller side (``spacerobot_mj.model``, ``spacerobot_mj.controllers``) never imports
MuJoCo; the ground truth (``spacerobot_mj.sim``) and the sinks (``spacerobot_mj.logging``) do.
"""

import os

# Offscreen rendering on the CPU: must be set before mujoco is first imported.
os.environ.setdefault("MUJOCO_GL", "egl")

from .controllers import CONTROLLERS, DEFAULT_CONTROLLER, Controller, Observation, Reference, make_controller  # noqa: E402
from .model import TABLE1, BodyParams, ReducedModel, RobotParams  # noqa: E402
from .scenario import Scenario, ScenarioError, load_scenario, parse_scenario, with_impedance  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "CONTROLLERS",
    "DEFAULT_CONTROLLER",
    "TABLE1",
    "BodyParams",
    "Controller",
    "Observation",
    "ReducedModel",
    "Reference",
    "RobotParams",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "make_controller",
    "parse_scenario",
    "run",
    "compute_metrics",
    "with_impedance",
]


def __getattr__(name: str):
    # The run loop and metrics import MuJoCo: load them on first use so that importing the
    # controller side stays MuJoCo-free.
    if name == "run":
        from .runner import run

        return run
    if name == "compute_metrics":
        from .metrics import compute_metrics

        return compute_metrics
    raise AttributeError(f"module 'spacerobot_mj' has no attribute {name!r}")
