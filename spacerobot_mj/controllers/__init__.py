"""Controllers: the protocol, the paper's RBFNN impedance controller, its baselines and the project default.

No MuJoCo here: controllers see observations and references, return torques (docs/controllers.md).
Each bundled controller is registered by name with a factory that takes its options as keyword
arguments; the belief reaches it through ``reset(belief, dt)``.
"""

from __future__ import annotations

import inspect
import math
import typing
from collections.abc import Callable
from typing import Any

from .base import Admittance, ImpedanceController
from .compliance import TipCompliance
from .estimation import EstimatedController, SensorEstimator
from .interface import STATE_KEYS, Controller, Observation, Reference
from .loading import (
    REGISTRY,
    ControllerEntry,
    ControllerError,
    LoadedController,
    load_controller,
    register_controller,
)
from .model_based import ModelBasedController, _compliance_from
from .ppc import PPCController
from .rbf import RBFController, RBFNetwork

__all__ = [
    "Admittance",
    "Controller",
    "ControllerEntry",
    "ControllerError",
    "ImpedanceController",
    "LoadedController",
    "ModelBasedController",
    "Observation",
    "PPCController",
    "RBFController",
    "RBFNetwork",
    "Reference",
    "REGISTRY",
    "STATE_KEYS",
    "DEFAULT_CONTROLLER",
    "EstimatedController",
    "SensorEstimator",
    "TipCompliance",
    "load_controller",
    "register_controller",
]

_HIDDEN = ("params", "dt", "name")  # set by reset(belief, dt) or fixed by the registered name


def _bundled(cls: type, make: Callable[..., Any], **extra: inspect.Parameter) -> Callable[..., Any]:
    """``make`` with the signature of ``cls``'s options (plus ``extra``), so options are checked by name and type."""
    hints = typing.get_type_hints(cls)
    params = [
        p.replace(annotation=hints.get(n, p.annotation), kind=inspect.Parameter.KEYWORD_ONLY)
        for n, p in inspect.signature(cls).parameters.items()
        if n not in _HIDDEN and n not in extra
    ]
    params += list(extra.values())
    make.__signature__ = inspect.Signature(params)  # type: ignore[attr-defined]
    return make


def _kw(name: str, default: Any, annotation: Any) -> inspect.Parameter:
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=annotation)


def _rbf(**kw: Any) -> ImpedanceController:
    return RBFController(name="rbf", **_network(kw, default={}))


def _rbf_ff(**kw: Any) -> ImpedanceController:
    kw.setdefault("force_feedforward", True)
    return RBFController(name="rbf_ff", **_network(kw, default={}))


def _pd(**kw: Any) -> ImpedanceController:
    return RBFController(network=None, name="pd", **kw)


def _computed_torque(**kw: Any) -> ImpedanceController:
    kw.setdefault("delay_compensation", True)
    return ModelBasedController(name="computed_torque", **kw)


_computed_torque.needs_truth = True  # type: ignore[attr-defined]  # the oracle: handed the true parameters


#: The fed-forward wrench's low-pass once the sensor pre-stage has seen real sensors, along n and across it [Hz]
#: (docs/controllers.md).
ENGAGED_WRIST_LOWPASS_HZ = (100.0, 150.0)


def _nominal_rbf(force_integral: float = 200.0, estimator: dict | None = None, actuators: dict | None = None,
                 compliance: dict | None = None, **kw: Any) -> EstimatedController:  # fmt: skip
    # Drives the robot knows to lag (the `actuators` option): the plug's inertial wrench is taken out of the wrist
    # feedforward from the first step, as the pre-stage does once it sees real sensors (docs/controllers.md).
    # Sensors the robot knows to be late (the estimator's `delay_s`): the same. Rate sensors (gyro-like, no
    # differenced encoder) leave the pre-stage no evidence, so without being told it would not engage it.
    est = _estimator(estimator or {})
    if drive_lag_s(actuators or {}) > 0.0 or est.delay_s > 0.0:
        kw.setdefault("delay_compensation", True)
    # Gamma 500: effective extra P gain Gamma |Phi|^2 stays near K_P (2000+ chatters; docs/controllers.md).
    # The selective compliance about the tip (controllers/compliance.py): on unless `compliance = {enabled = false}`.
    kw["compliance"] = _compliance_from(compliance or {})
    ctrl = ModelBasedController(name="nominal_rbf", **_network(kw, default={"gamma": 500.0, "sigma": 0.01}))
    ctrl.admittance.force_integral = force_integral  # static-force integral (docs/controllers.md)
    # The sensor pre-stage (controllers/estimation.py): a pass-through with ideal sensors; once it sees real
    # ones, the plug's inertial wrench is taken out of the wrist feedforward (unless delay_compensation is set).
    engage: dict[str, Any] = {} if "delay_compensation" in kw else {"delay_compensation": True}
    for key, f in zip(("wrist_lowpass_hz", "wrist_lowpass_lateral_hz"), ENGAGED_WRIST_LOWPASS_HZ):
        if key not in kw:
            engage[key] = f
    return EstimatedController(ctrl, est, engage=engage)


#: What the controller is told of its drives by class name: the datasheet figures of the hardware classes of
#: docs/sensing.md (the controller's own copy: it never reads the simulator's ``sensing.ACTUATOR_PRESETS``;
#: tests/test_drive_lag.py checks that the two tables name the same figures).
DRIVE_DATASHEETS: dict[str, dict[str, float]] = {
    "ideal": {"delay_s": 0.0, "bandwidth_hz": 0.0},
    "realistic": {"delay_s": 0.001, "bandwidth_hz": 66.0},
}
#: the keys of a scenario's ``[actuators]`` table (torque_limit_nm and resolution_nm are accepted, not used)
DRIVE_KEYS = ("preset", "torque_limit_nm", "bandwidth_hz", "resolution_nm", "delay_s")


def drive_lag_s(actuators: dict[str, Any]) -> float:
    """The lag of the robot's drives as a controller is told it: a table with the keys of a scenario's
    ``[actuators]`` (docs/sensing.md; ``preset`` first, then the keys given), the dead time ``delay_s`` plus the time
    constant 1 / (2 pi ``bandwidth_hz``) of the first-order torque response [s]; 0 for instantaneous drives.
    nominal_rbf uses only whether it is > 0 (the compensation on from the first step); the value itself is for a
    user's own controller, which may use it."""
    bad = [k for k in actuators if k not in DRIVE_KEYS]
    if bad:
        raise ValueError(f"actuators: unknown option {bad[0]!r}; valid: {', '.join(DRIVE_KEYS)}")
    preset = actuators.get("preset", "ideal")
    if preset not in DRIVE_DATASHEETS:
        raise ValueError(f"actuators.preset: unknown preset {preset!r}; valid: {', '.join(DRIVE_DATASHEETS)}")
    table = {**DRIVE_DATASHEETS[preset], **actuators}
    for k in ("delay_s", "bandwidth_hz"):
        v = table[k]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0.0:
            raise ValueError(f"actuators.{k}: expected a finite number >= 0, got {v!r}")
    bw = float(table["bandwidth_hz"])
    return float(table["delay_s"]) + (1.0 / (2.0 * math.pi * bw) if bw > 0.0 else 0.0)


def _estimator(options: dict[str, Any]) -> SensorEstimator:
    """A :class:`SensorEstimator` from a table of its options (unknown keys: a one-line error naming the valid)."""
    valid = ("rates", "rate_observer_hz", "lateral", "lateral_lowpass_hz", "delay_s")
    bad = [k for k in options if k not in valid]
    if bad:
        raise ValueError(f"estimator: unknown option {bad[0]!r}; valid: {', '.join(valid)}")
    return SensorEstimator(**options)


def _ppc(**kw: Any) -> ImpedanceController:
    return PPCController(**kw)


def _network(kw: dict[str, Any], default: dict[str, Any]) -> dict[str, Any]:
    """``network`` given as a table of :class:`RBFNetwork` fields (over ``default``) becomes the network."""
    net = kw.get("network", default)
    if isinstance(net, dict):
        valid = ("centres", "width", "gamma", "sigma")
        bad = [k for k in net if k not in valid]
        if bad:
            raise ValueError(f"network: unknown option {bad[0]!r}; valid: {', '.join(valid)}")
        kw["network"] = RBFNetwork(**{**default, **net})
    return kw


_NET = _kw("network", None, dict)
_FI = _kw("force_integral", 200.0, float)
_EST = _kw("estimator", None, dict)
_ACT = _kw("actuators", None, dict)
_COMP = _kw("compliance", None, dict)
_NOMINAL_OPTIONS = {"network": _NET, "force_integral": _FI, "estimator": _EST, "actuators": _ACT, "compliance": _COMP}
#: name -> (factory, one-line description), in the order `spacerobot-mj list` shows them.
_BUNDLED = {
    "nominal_rbf": (
        _bundled(ModelBasedController, _nominal_rbf, **_NOMINAL_OPTIONS),
        "default: nominal-model computed torque + adaptive RBF residual + wrist feedforward + tip compliance",
    ),
    "rbf": (
        _bundled(RBFController, _rbf),
        "the paper's adaptive RBFNN controller, Table 2 gains (Liu & Chen 2023, eq. 11-17)",
    ),
    "rbf_ff": (
        _bundled(RBFController, _rbf_ff),
        "the paper's controller plus eq. 28 read as force feedforward J_Bt^T n F_yd",
    ),
    "pd": (_bundled(RBFController, _pd), "the paper's controller with the RBFNN off (its ablation)"),
    "ppc": (
        _bundled(PPCController, _ppc),
        "prescribed-performance baseline, a reconstruction of the paper's ref. [20]",
    ),
    "computed_torque": (
        _bundled(ModelBasedController, _computed_torque),
        "oracle: computed torque with the TRUE model (upper bound; given the true parameters)",
    ),
}


for _name, (_factory, _desc) in _BUNDLED.items():
    register_controller(_name, _factory, _desc)

DEFAULT_CONTROLLER = "nominal_rbf"
