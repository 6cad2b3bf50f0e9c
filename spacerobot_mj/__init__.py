"""spacerobot-mj: a MuJoCo ground-truth testbed for on-orbit insertion and extraction by a
free-floating space robot (Liu & Chen, Aerospace 2023, 10, 466).

The public API::

    import spacerobot_mj as sr
    sc = sr.load_scenario("insertion_constant_friction")        # a bundled name or a path
    result = sr.run(sc, controller=MyController())                # or a name, "file.py:Name", "pkg.mod:Name"
    result.metrics                                                # the metrics.json dictionary
    result.trajectory["X"]                                        # recorded channels (docs/metrics.md)
    result.save("runs/mine")                                      # the files the CLI writes

The controller side (``spacerobot_mj.model``, ``spacerobot_mj.controllers``) never imports MuJoCo; the
ground truth (``spacerobot_mj.sim``) and the sinks (``spacerobot_mj.output``) do, and are loaded on use.
"""

from .controllers import (
    DEFAULT_CONTROLLER,
    REGISTRY,
    STATE_KEYS,
    Controller,
    ControllerError,
    ImpedanceController,
    Observation,
    Reference,
    load_controller,
    register_controller,
)
from .core.scenario import Scenario, ScenarioError, load_scenario, parse_scenario, with_impedance
from .core.trajectory import Trajectory
from .model import TABLE1, BodyParams, RobotParams, TaskModel

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_CONTROLLER",
    "REGISTRY",
    "STATE_KEYS",
    "TABLE1",
    "BodyParams",
    "Controller",
    "ControllerError",
    "ImpedanceController",
    "Observation",
    "PhysicsError",
    "Reference",
    "RobotParams",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "TaskModel",
    "Trajectory",
    "compute_metrics",
    "load_controller",
    "load_scenario",
    "parse_scenario",
    "register_controller",
    "run",
    "with_impedance",
]

_LAZY = {  # these import MuJoCo: loaded on first use, so that the controller side stays MuJoCo-free
    "run": ("core.loop", "run"),
    "RunResult": ("core.loop", "RunResult"),
    "PhysicsError": ("sim.plant", "PhysicsError"),
    "compute_metrics": ("core.metrics", "compute_metrics"),
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        return getattr(importlib.import_module(f".{module}", __name__), attr)
    raise AttributeError(f"module 'spacerobot_mj' has no attribute {name!r}")
