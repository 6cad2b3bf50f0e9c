"""Ground truth: the MJCF compiled by MuJoCo, the plant of a run and its recorder. Only this subpackage (and the
sinks that render or log it) imports ``mujoco``; the controller package never does. Its modules are imported on
use (``spacerobot_mj.sim.hole`` holds the constants the metrics need, without MuJoCo)."""

_FROM = {
    "scene_xml": "mjcf",
    "ModelIndex": "mjcf",
    "ModelNameError": "mjcf",
    "build_spec": "mjcf",
    "load_model": "mjcf",
    "truth_params": "mjcf",
    "ClearanceHole": "clearance",
    "apply_clearance_hole": "clearance",
}
__all__ = sorted(_FROM)


def __getattr__(name: str):
    if name in _FROM:
        import importlib

        return getattr(importlib.import_module(f".{_FROM[name]}", __name__), name)
    raise AttributeError(f"module 'spacerobot_mj.sim' has no attribute {name!r}")
