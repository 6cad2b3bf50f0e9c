"""Placeholder friction fixture (replaced by the calibrated one)."""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np


@dataclass
class FrictionState:
    target_n: float = 0.0
    depth_m: float = 0.0
    engaged: bool = False
    stuck: bool = False
    events: list[str] = field(default_factory=list)


class FrictionFixture:
    def __init__(self, model, ix, profile: dict):
        self.model, self.ix, self.profile = model, ix, profile
        self.mu = float(model.geom_friction[ix.geom_pads[0], 0])
        self.state = FrictionState()

    def reset(self, data) -> None:
        self.state = FrictionState()

    def depth(self, data) -> float:
        R = data.site_xmat[self.ix.site_mouth].reshape(3, 3)
        r = data.site_xpos[self.ix.site_tip] - data.site_xpos[self.ix.site_mouth]
        return float(-(R.T @ r)[1])

    def update(self, data, t: float) -> FrictionState:
        kind = self.profile.get("kind", "none")
        depth = self.depth(data)
        target = 0.0 if kind == "none" else float(self.profile.get("kinetic_n", 9.5))
        n = target / (2 * self.mu)
        self.model.actuator_forcerange[self.ix.act_clamp, 1] = n
        self.state = FrictionState(target_n=target if depth > 0 else 0.0, depth_m=depth, engaged=depth > 0)
        return self.state


def axial_contact_force(model, data, ix, axis_world: np.ndarray) -> float:
    adr = ix.sensor_contact
    f = data.sensordata[adr + 1 : adr + 4]
    return float(f @ axis_world)
