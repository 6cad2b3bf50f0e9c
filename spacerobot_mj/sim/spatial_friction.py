"""The spatial hole's friction: n pads pressing radially on a round plug, every resistance by contact.

Sliding friction is contact, as in the planar hole (:mod:`spacerobot_mj.sim.friction`): each of the n pads
(four ball plungers in ``models/spatial_robot``) is driven by a clamp, a stiff servo toward a soft stop whose
push is capped at N by ``forcerange``; with the plug between the pads the servos saturate, each pad presses with
exactly N, the radial forces cancel, and the Coulomb friction on the plug is

    F_f = sum_i mu N_i = n mu N        (elliptic cones, the pads' mu wins the mixing by priority)

so this module writes N = F / (n mu) at run time, from the scenario's :class:`FrictionProfile` (Liu & Chen
2023, section 5: 9.5 N; 19.5 N after the friction jump at 41 mm; 18.5 N static, then 9.5 + 100 s N).

**Static holds are contact too** (the planar hole needs a tendon lock for them): in 3-D every contact tangent
of a pad has a degree of freedom (the plug's twist about its axis is the wrist's last joint, or the rig's roll
joint), so MuJoCo's noslip solver removes the soft contact's creep. Measured in the rig
(rigs/spatial_calibrate.py): creep under a 90 % hold 0.031 / 0.029 mm/s (5.2 after the jump / 5.3) without noslip,
0.000 mm/s with it; without the twist DOF noslip did nothing (the planar pitfall of docs/contact.md).
Wherever the profile has a static limit (5.2 from the friction jump on, 5.3 until the first breakaway) the pads press
for that limit and noslip runs (the scene's ``noslip_iterations``); otherwise noslip is off. At the 5.3
breakaway the clamps drop to the sliding level 9.5 N in the same step: one coefficient mu in MuJoCo, two
levels of N. Noslip's forces are contact forces between the plug and the pads: internal, momentum is kept.

Why not :class:`~spacerobot_mj.sim.friction.FrictionFixture` itself: it hard-codes two clamps (``_act0``,
``_act1``, the factor 2 mu) and the planar hole lock (a tendon it requires). The profile, the state tuple, the
clamp closure over the nose and the event rules are reused from it unchanged; a FrictionFixture generalised to
n clamps and an optional lock would make this class unnecessary (docs/spatial_model.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from .friction import (
    BREAKAWAY_SPEED_M_S,
    CLAMP_OPEN_FRACTION,
    PLUG_OUT_DEPTH_M,
    FrictionProfile,
    FrictionState,
    clamp_closure,
)
from .spatial_model import PAD_NAMES

__all__ = ["ENGAGE_S", "SpatialFixtureIndex", "SpatialFrictionFixture", "pad_mu"]

ENGAGE_S = 0.05
"""[s] after :meth:`SpatialFrictionFixture.reset` the clamps' cap rises linearly to N over this time. A plug that
starts in the hole is free but for the pads (extraction): clamped at once by 4 x 18.5 N from rest, the pads' impact
cost 6.4e-10 kg m/s of linear momentum under RK4 (and knocked the plug over with the capsule pads tried first);
ramped over 50 ms, 2.5e-13. Ten times the pad contact's time constant, far below any scenario's time scale."""


@dataclass(frozen=True)
class SpatialFixtureIndex:
    """The ids the fixture needs (the fields of :class:`~spacerobot_mj.sim.friction.FixtureIndex`, n pads)."""

    act_clamp: np.ndarray
    geom_plug: int
    geom_pads: np.ndarray
    site_tip: int
    site_mouth: int
    sensor_contact: int  # address: found, then the net force on the plug (3, world frame)
    sensor_pads: np.ndarray  # addresses: plug-pad contact found, per pad
    sensor_tip_in_mouth: int  # address: the plug tip in the mouth frame (3)

    @classmethod
    def build(cls, model: mujoco.MjModel, pads: tuple[str, ...] = PAD_NAMES) -> SpatialFixtureIndex:
        from .mjcf import _id

        A, G, S, SN = (mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_SITE,
                       mujoco.mjtObj.mjOBJ_SENSOR)  # fmt: skip

        def sadr(n: str) -> int:
            return int(model.sensor_adr[_id(model, SN, n, "sensor", model.nsensor)])

        return cls(
            act_clamp=np.array([_id(model, A, "clamp_" + p[4:], "actuator", model.nu) for p in pads], dtype=int),
            geom_plug=_id(model, G, "plug", "geom", model.ngeom),
            geom_pads=np.array([_id(model, G, p, "geom", model.ngeom) for p in pads], dtype=int),
            site_tip=_id(model, S, "plug_tip", "site", model.nsite),
            site_mouth=_id(model, S, "hole_mouth", "site", model.nsite),
            sensor_contact=sadr("plug_contact"),
            sensor_pads=np.array([sadr(p + "_contact") for p in pads], dtype=int),
            sensor_tip_in_mouth=sadr("plug_tip_in_mouth"),
        )


def pad_mu(model: mujoco.MjModel, ix: Any) -> float:
    """Sliding mu of the plug-pad pairs after MuJoCo's mixing (the higher priority's mu; the max at equal
    priority). Raises unless every pad gives the same mu > 0."""
    pp = int(model.geom_priority[ix.geom_plug])
    mu_plug = float(model.geom_friction[ix.geom_plug, 0])
    mus = []
    for g in ix.geom_pads:
        pg, mu = int(model.geom_priority[g]), float(model.geom_friction[g, 0])
        mus.append(mu if pg > pp else mu_plug if pg < pp else max(mu, mu_plug))
    if max(mus) - min(mus) > 1e-12 or min(mus) <= 0:
        raise ValueError(f"pad friction coefficients must be equal and > 0, got {mus}")
    return mus[0]


class SpatialFrictionFixture:
    """Sets the n clamps' force and the noslip solve from a :class:`FrictionProfile` and the plug's state.

    The same calls as :class:`~spacerobot_mj.sim.friction.FrictionFixture`: :meth:`reset` once, then
    :meth:`update` after each ``mj_forward`` (it reads sensors, which ``mj_step`` under RK4 leaves one step
    old). ``FrictionState.locked`` means: stuck under a static limit, held by the pads' friction with noslip.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        ix: Any,
        profile: FrictionProfile,
        breakaway_speed: float = BREAKAWAY_SPEED_M_S,
        open_stop_m: np.ndarray | None = None,
    ) -> None:
        self.model = model
        self.profile = profile
        self.mu = pad_mu(model, ix)
        self.breakaway_speed = float(breakaway_speed)
        self._act = np.asarray(ix.act_clamp, dtype=int)
        self.n_pads = int(self._act.size)
        self._sensor = int(ix.sensor_contact)
        self._pad_sensors = np.asarray(ix.sensor_pads, dtype=int)
        self._tip_y = int(ix.sensor_tip_in_mouth) + 1  # the mouth frame's y of the tip
        self._noslip_iterations = int(model.opt.noslip_iterations)
        self._opt, self._forcerange = model.opt, model.actuator_forcerange  # views of the model (stable)
        self._noslip: bool | None = None  # the switch as last written
        if self._noslip_iterations <= 0:
            raise ValueError("static holds need noslip: set <option noslip_iterations> > 0 in the scene")
        if open_stop_m is None:
            if not model.nkey:
                raise ValueError("the model has no keyframe to take the clamps' open stop from: pass open_stop_m")
            open_stop_m = model.key_ctrl[0, self._act]
        self._stop_open = np.array(open_stop_m, dtype=float)
        self._stop_closed = model.actuator_ctrlrange[self._act, 1].copy()
        self.reset_flags()

    # -- state -------------------------------------------------------------------------------
    def reset_flags(self) -> None:
        """Forget the events (a new scenario)."""
        self._touched = self._jumped = self._broken = self._out = self._was_stuck = False
        self._depth0 = 0.0
        self._prev: tuple[float, float] | None = None
        self.target_n = 0.0
        self._t_reset: float | None = None
        self._cap = float("nan")
        self._closure = float("nan")
        self.locked = False
        self._noslip = None
        self._set_noslip(False)

    def reset(self, data: mujoco.MjData) -> None:
        """Start a scenario from ``data``'s current state (forwarded here once)."""
        self.reset_flags()
        mujoco.mj_forward(self.model, data)
        self._depth0 = self.depth(data)
        self._t_reset = float(data.time)
        self._apply(self._depth0, data, float(data.time))

    def depth(self, data: mujoco.MjData) -> float:
        """Plug-tip depth below the mouth along the hole axis [m], > 0 inside."""
        return -float(data.sensordata[self._tip_y])

    # -- the profile ------------------------------------------------------------------------
    def _target(self, depth: float) -> float:
        """The resistance [N] the profile asks now (static limit while one applies, else sliding)."""
        p = self.profile
        if p.kind == "none":
            return 0.0
        if p.kind == "constant":
            return p.kinetic_n
        if p.kind == "jump":
            return p.jump_n if self._jumped else p.kinetic_n
        if self._out:
            return 0.0
        if not self._broken:
            return p.static_n
        return p.kinetic_n + p.slope_n_per_m * max(self._depth0 - depth, 0.0)

    def _static_limit(self) -> float | None:
        p = self.profile
        if p.kind == "jump" and self._jumped:
            return p.jump_n
        if p.kind == "extraction" and not self._broken and not self._out:
            return p.static_n
        return None

    def _set_noslip(self, on: bool) -> None:
        if on is not self._noslip:  # written where it changes (and after a reset)
            self._opt.noslip_iterations = self._noslip_iterations if on else 0
            self._noslip = on

    def _apply(self, depth: float, data: mujoco.MjData, t: float) -> None:
        """Write the clamps' soft stop (closure over the nose) and their cap N = target / (n mu), the cap's closure
        ramped in over ``ENGAGE_S`` after the reset."""
        self.target_n = self._target(depth)
        x = clamp_closure(depth)
        if x != self._closure:
            self._closure = x
            data.ctrl[self._act] = self._stop_open + (self._stop_closed - self._stop_open) * x
        if self._t_reset is not None and t - self._t_reset < ENGAGE_S:
            x *= max(t - self._t_reset, 0.0) / ENGAGE_S
        cap = self.target_n * (CLAMP_OPEN_FRACTION + (1.0 - CLAMP_OPEN_FRACTION) * x) / (self.n_pads * self.mu)
        if cap != self._cap:
            self._cap = cap
            self._forcerange[self._act, 1] = cap
        self._set_noslip(self._static_limit() is not None)

    def update(self, data: mujoco.MjData, t: float) -> FrictionState:
        """Advance the event logic on ``data`` at time ``t`` [s]; write the clamps and the noslip switch."""
        sd = data.sensordata
        depth = -float(sd[self._tip_y])
        prev = self._prev
        speed = 0.0 if prev is None or t <= prev[1] else (depth - prev[0]) / (t - prev[1])
        self._prev = (depth, t)
        engaged = bool(np.any(sd[self._pad_sensors] > 0))
        stuck = engaged and abs(speed) < self.breakaway_speed
        events: list[str] = []
        if not self._touched and sd[self._sensor] > 0:
            self._touched = True
            events.append("first contact")
        kind = self.profile.kind
        if kind == "jump" and not self._jumped and depth >= self.profile.jump_depth_m:
            self._jumped = True
            events.append("friction jump")
        if engaged and self._was_stuck and not stuck:
            events.append("breakaway")
            self._broken = True
        if not engaged and depth < PLUG_OUT_DEPTH_M and self._broken and not self._out and kind == "extraction":
            self._out = True
            events.append("plug out")
        self._was_stuck = stuck
        sat = True
        if engaged:
            sat = bool(np.all(data.actuator_force[self._act] >= self._cap * (1.0 - 1e-6)))
        self._apply(depth, data, t)
        self.locked = stuck and self._static_limit() is not None
        return FrictionState(self.target_n, depth, engaged, stuck, speed, events, sat, self.locked)
