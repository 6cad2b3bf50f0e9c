"""Ground truth: the MJCF compiled by MuJoCo. Only this subpackage (and the sinks that render or
log it) imports ``mujoco``; the controller package never does."""

from .model import MODELS_DIR, SCENE_XML, ModelIndex, ModelNameError, build_spec, load_model, truth_params

__all__ = ["MODELS_DIR", "SCENE_XML", "ModelIndex", "ModelNameError", "build_spec", "load_model", "truth_params"]
