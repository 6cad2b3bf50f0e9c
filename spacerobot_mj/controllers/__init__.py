"""Controllers: the paper's RBFNN impedance controller, its baselines and the project default.

No MuJoCo here: controllers see observations and references, return torques.
"""

from __future__ import annotations

from collections.abc import Callable

from ..model.params import RobotParams
from .base import Admittance, Controller, Observation, Reference
from .model_based import ModelBasedController
from .rbf import RBFController, RBFNetwork

__all__ = [
    "Admittance",
    "Controller",
    "ModelBasedController",
    "Observation",
    "RBFController",
    "RBFNetwork",
    "Reference",
    "CONTROLLERS",
    "DEFAULT_CONTROLLER",
    "make_controller",
]


def _rbf(belief: RobotParams, truth: RobotParams, dt: float, **kw) -> Controller:
    return RBFController(params=belief, dt=dt, name="rbf", **kw)


def _rbf_ff(belief: RobotParams, truth: RobotParams, dt: float, **kw) -> Controller:
    kw.setdefault("force_feedforward", True)
    return RBFController(params=belief, dt=dt, name="rbf_ff", **kw)


def _pd(belief: RobotParams, truth: RobotParams, dt: float, **kw) -> Controller:
    return RBFController(params=belief, dt=dt, network=None, name="pd", **kw)


def _computed_torque(belief: RobotParams, truth: RobotParams, dt: float, **kw) -> Controller:
    # The oracle: it is handed the true parameter set on purpose.
    kw.setdefault("delay_compensation", True)
    return ModelBasedController(params=truth, dt=dt, name="computed_torque", **kw)


def _nominal_rbf(belief: RobotParams, truth: RobotParams, dt: float, **kw) -> Controller:
    # Gamma 500: effective extra P gain Gamma |Phi|^2 stays near K_P (2000+ chatters; docs/controllers.md).
    net = RBFNetwork(**kw.pop("network", {"gamma": 500.0, "sigma": 0.01}))
    ctrl = ModelBasedController(params=belief, dt=dt, network=net, name="nominal_rbf", **kw)
    ctrl.admittance.force_integral = 200.0  # static-force integral (docs/controllers.md)
    return ctrl


def _ppc(belief: RobotParams, truth: RobotParams, dt: float, **kw) -> Controller:
    from .ppc import PPCController

    return PPCController(params=belief, dt=dt, **kw)


#: name -> (factory, one-line description)
CONTROLLERS: dict[str, tuple[Callable[..., Controller], str]] = {
    "nominal_rbf": (_nominal_rbf, "default: nominal-model computed torque + adaptive RBF residual + wrist feedforward"),
    "rbf": (_rbf, "the paper's adaptive RBFNN controller, Table 2 gains (Liu & Chen 2023, eq. 11-17)"),
    "rbf_ff": (_rbf_ff, "the paper's controller plus eq. 28 read as force feedforward J_Bt^T n F_yd"),
    "pd": (_pd, "the paper's controller with the RBFNN off (its ablation)"),
    "ppc": (_ppc, "prescribed-performance baseline, a reconstruction of the paper's ref. [20]"),
    "computed_torque": (_computed_torque, "oracle: computed torque with the TRUE model (upper bound)"),
}
DEFAULT_CONTROLLER = "nominal_rbf"


def make_controller(name: str, belief: RobotParams, truth: RobotParams, dt: float, options: dict | None = None):
    """Build a controller by name; ``options`` override constructor fields."""
    if name not in CONTROLLERS:
        raise KeyError(f"unknown controller {name!r}; valid: {', '.join(CONTROLLERS)}")
    opts = dict(options or {})
    adm = opts.pop("admittance", None)
    ctrl = CONTROLLERS[name][0](belief, truth, dt, **opts)
    if adm:
        ctrl.admittance = Admittance(**adm)
    return ctrl
