"""Naming and building the spatial robot's controllers (``[control] controller`` of a spatial scenario).

The planar registry (:mod:`spacerobot_mj.controllers.loading`) holds controllers of the planar protocol; a spatial
scenario names one of :data:`SPATIAL_CONTROLLERS` (their factories resolved when first built, so listing them
imports no Pinocchio), or ``file.py:Name`` / ``module:Name`` as a planar one does. Options are checked against the
factory's parameters before the call (an unknown option or a wrong type is one :class:`ControllerError`).
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from typing import Any

from .loading import ControllerError, LoadedController, check_instance, check_options, load_controller, source_of

__all__ = ["SPATIAL_CONTROLLERS", "load_spatial_controller"]

#: name -> ("module:factory", one-line description), in the order `spacerobot-mj list` shows them
SPATIAL_CONTROLLERS: dict[str, tuple[str, str]] = {
    "spatial_nominal": (
        "spacerobot_mj.controllers.spatial:nominal",
        "default: nominal-model computed torque + impedance along n + wrist feedforward (Pinocchio)",
    ),
    "spatial_nominal_rbf": (
        "spacerobot_mj.controllers.spatial:nominal_rbf",
        "spatial_nominal plus the paper's adaptive RBF networks on the residual (eq. 14-16), nine channels",
    ),
    "spatial_pd": (
        "spacerobot_mj.controllers.spatial:pd",
        "the paper's law with the RBFNN off, lifted to the 9-D task (its ablation)",
    ),
}


def _factory(target: str) -> Any:
    module, _, attr = target.partition(":")
    return getattr(importlib.import_module(module), attr)


def load_spatial_controller(spec: Any, options: Mapping[str, Any] | None = None) -> LoadedController:
    """A spatial controller: a bundled name (:data:`SPATIAL_CONTROLLERS`), ``file.py:Name`` or ``module:Name``
    (as :func:`~spacerobot_mj.controllers.loading.load_controller`), an object with ``compute``, or a
    :class:`LoadedController` (returned as it is)."""
    if isinstance(spec, LoadedController):
        return spec
    if not isinstance(spec, str):
        if options:
            raise ControllerError("options apply to a controller given by name, not to a controller object")
        label = str(getattr(spec, "name", None) or type(spec).__name__)
        check_instance(spec, label)
        return LoadedController(spec, label, False, source_of(spec, label, None))
    if ":" in spec:
        return load_controller(spec, options)
    if spec not in SPATIAL_CONTROLLERS:
        names = ", ".join(SPATIAL_CONTROLLERS) or "(none)"
        raise ControllerError(f"unknown spatial controller {spec!r}; the spatial robot's: {names} (or file.py:Name, "
                              "module:Name)")  # fmt: skip
    factory = _factory(SPATIAL_CONTROLLERS[spec][0])
    opts = dict(options or {})
    check_options(factory, opts, spec)
    try:
        ctrl = factory(**opts)
    except (TypeError, ValueError) as exc:
        raise ControllerError(f"controller {spec}: building it failed: {exc}") from None
    check_instance(ctrl, spec)
    return LoadedController(ctrl, spec, False, source_of(factory, spec, opts))
