"""Ground-truth insertion/extraction friction of the hole fixture.

Sliding friction is real MuJoCo contact: two 50 g capsule pads on slide joints ``pad_left``/
``pad_right`` are pressed on the plug by the clamp actuators ``clamp_left``/``clamp_right`` (a stiff
servo toward a soft stop, its push capped at N). With the plug between the pads and the clamps
closed, the soft stop lies 5 mm past the plug surface, far beyond any penetration of the pads, so
the servo saturates and each pad presses with exactly N [N] whatever the contact's solref/solimp;
the Coulomb sliding friction on the plug is

    F_f = 2 * mu * N        (two pads, elliptic cone, pads' mu wins the mixing by priority)

This module chooses N at run time, ``model.actuator_forcerange[clamp, 1] = F_target / (2 mu)``,
following the scenario's friction profile (Liu & Chen 2023, Section 5: 5.1 constant 9.5 N; 5.2 a jump at
41 mm that raises it to 19.5 N, the paper's "jam"; 5.3 extraction, static 18.5 N then 9.5 + 100 s N),
and closes the clamps over the plug's nose (:func:`clamp_closure`).

Static holds are not contact. MuJoCo's soft contact lets a plug held below mu N creep, at a rate set
by solref, solimp and impratio (0.03 mm/s bundled, up to 46 mm/s across ordinary ranges), and the
noslip solver does nothing for elliptic cones in this planar model. Wherever the profile has a static
limit (5.2 from the jump on, 5.3 until the first breakaway) and the plug is stuck, the **hole lock**
holds it: a spatial tendon ``hole_lock`` from the hole (carrier side) to the plug tip whose
frictionloss is set to the static limit, solved without creep by noslip. Meanwhile the pads keep
pressing (condim 1: frictionless), so the hold is exactly the limit; once the plug slips faster than
``breakaway_speed`` the lock is released and the pads' friction is back. Both act between carrier-side
bodies and the plug: linear momentum is conserved.

Sign conventions (measured, docs/contact.md): the ``plug_contact`` sensor (``data="found force"``,
``reduce="netforce"``, ``geom2="plug"``) gives the net contact force exerted ON the plug, in the
world frame. :func:`axial_contact_force` projects it on the hole's outward axis (hole frame +y,
pointing out of the mouth): it reads +F_f while the plug is pushed in, -F_f while it is pulled out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import mujoco
import numpy as np

from .hole import FULL_ENGAGEMENT_DEPTH_M, PLUG_OUT_DEPTH_M  # noqa: F401  (re-exported)
from .spec import EVENTS, PROFILE_KINDS, FrictionProfile  # noqa: F401  (re-exported)

__all__ = [
    "BREAKAWAY_SPEED_M_S",
    "EVENTS",
    "PROFILE_KINDS",
    "FixtureIndex",
    "FrictionFixture",
    "FrictionProfile",
    "FrictionState",
    "axial_contact_force",
    "axial_contact_forces",
    "clamp_closure",
    "effective_pad_mu",
]

LOCK_TENDON = "hole_lock"  # the MJCF tendon of the hole lock
_TENDON_FRICTION = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON)

BREAKAWAY_SPEED_M_S = 1e-3
"""Slip speed [m/s] above which a stuck plug counts as broken away (and the hole lock lets go). Far above
the creep of a locked plug (none) and far below the scenario speeds (10-20 mm/s)."""
CLAMP_OPEN_DEPTH_M = 0.012  # tip depth [m] below which the clamps are open: the nose meets the pads at 12.2 mm
CLAMP_OPEN_FRACTION = 0.01  # fraction of N an open clamp presses with: enough to keep an empty pad on its stop


class FrictionState(NamedTuple):
    """What the fixture did in one :meth:`FrictionFixture.update` (a tuple: built every step)."""

    target_n: float
    """Commanded sliding/static friction 2 mu N [N] from now on."""
    depth_m: float
    """Plug-tip depth below the hole mouth along the hole axis [m]; > 0 inside."""
    engaged: bool
    """The plug touches at least one pad (it is between the pads)."""
    stuck: bool
    """Engaged and slipping slower than ``breakaway_speed`` along the hole axis."""
    slip_speed_m_s: float
    """Plug-tip speed along the hole axis relative to the hole [m/s], > 0 going in."""
    events: list[str]
    """Events that fired in this update, in ``EVENTS`` order."""
    clamp_saturated: bool = True
    """Both clamps deliver their full limit N (False while engaged means the soft stop was reached:
    contact penetration ate the interference, and the friction is below target)."""
    locked: bool = False
    """The hole lock holds the plug (stuck under a static limit): the static friction is the lock's,
    the pads press but are frictionless until the plug breaks away (docs/contact.md)."""
    lock_n: float = 0.0
    """The force the hole lock exerts on the plug along the hole's outward axis, in this state [N] (0 unlocked)."""


@dataclass(frozen=True)
class FixtureIndex:
    """The ids the fixture needs. ``spacerobot_mj.sim.mjcf.ModelIndex`` has the same fields, so
    either can be passed to :class:`FrictionFixture`; this one also resolves test rigs."""

    act_clamp: np.ndarray
    geom_plug: int
    geom_pads: np.ndarray
    site_tip: int
    site_mouth: int
    sensor_contact: int
    sensor_pads: np.ndarray
    sensor_tip_in_mouth: int

    @classmethod
    def build(cls, model: mujoco.MjModel) -> FixtureIndex:
        from .mjcf import _id

        counts = {
            mujoco.mjtObj.mjOBJ_ACTUATOR: ("actuator", model.nu),
            mujoco.mjtObj.mjOBJ_GEOM: ("geom", model.ngeom),
            mujoco.mjtObj.mjOBJ_SITE: ("site", model.nsite),
            mujoco.mjtObj.mjOBJ_SENSOR: ("sensor", model.nsensor),
        }

        def nid(t: mujoco.mjtObj, n: str) -> int:
            return _id(model, t, n, *counts[t])

        A, G, S, SN = (
            mujoco.mjtObj.mjOBJ_ACTUATOR,
            mujoco.mjtObj.mjOBJ_GEOM,
            mujoco.mjtObj.mjOBJ_SITE,
            mujoco.mjtObj.mjOBJ_SENSOR,
        )
        return cls(
            act_clamp=np.array([nid(A, "clamp_left"), nid(A, "clamp_right")]),
            geom_plug=nid(G, "plug"),
            geom_pads=np.array([nid(G, "pad_left"), nid(G, "pad_right")]),
            site_tip=nid(S, "plug_tip"),
            site_mouth=nid(S, "hole_mouth"),
            sensor_contact=int(model.sensor_adr[nid(SN, "plug_contact")]),
            sensor_pads=np.array([int(model.sensor_adr[nid(SN, f"pad_{s}_contact")]) for s in ("left", "right")]),
            sensor_tip_in_mouth=int(model.sensor_adr[nid(SN, "plug_tip_in_mouth")]),
        )


def clamp_closure(depth: float) -> float:
    """How far the clamps are closed [-] at plug-tip depth ``depth`` [m]: 0 (open) above
    ``CLAMP_OPEN_DEPTH_M``, 1 from full engagement (``FULL_ENGAGEMENT_DEPTH_M``) on, linear over the nose.

    Open: the soft stop sits at the keyframe's shallow lead-in and the push cap is ``CLAMP_OPEN_FRACTION``
    of N; closed: the stop sits at the top of the clamp's ctrlrange, so deep that the servo stays
    saturated (exactly N) whatever the pads' penetration, and the cap is N. Closing over the nose keeps
    the entry gentle (the nose meets pads on their shallow stop, under a small force) and lets the pads
    release the nose on the way out without a force step (docs/contact.md)."""
    x = (depth - CLAMP_OPEN_DEPTH_M) / (FULL_ENGAGEMENT_DEPTH_M - CLAMP_OPEN_DEPTH_M)
    return 0.0 if x <= 0.0 else 1.0 if x >= 1.0 else x  # clip to [0, 1] (min/max: 3x the time, every step)


def effective_pad_mu(model: mujoco.MjModel, ix: Any) -> float:
    """Sliding mu of the plug-pad pairs after MuJoCo's mixing: the higher-priority geom's mu,
    the max of the two at equal priority. Raises if the two pads differ."""
    mus = []
    pp = int(model.geom_priority[ix.geom_plug])
    for g in ix.geom_pads:
        pg = int(model.geom_priority[g])
        if pg > pp:
            mus.append(float(model.geom_friction[g, 0]))
        elif pg < pp:
            mus.append(float(model.geom_friction[ix.geom_plug, 0]))
        else:
            mus.append(max(float(model.geom_friction[g, 0]), float(model.geom_friction[ix.geom_plug, 0])))
    if abs(mus[0] - mus[1]) > 1e-12 or mus[0] <= 0:
        raise ValueError(f"pad friction coefficients must be equal and > 0, got {mus}")
    return mus[0]


def axial_contact_force(model: mujoco.MjModel, data: mujoco.MjData, ix: Any) -> float:
    """Net contact force ON the plug along the hole's outward axis [N] (hole frame +y).

    From the ``plug_contact`` sensor (found, then the 3-D net force on geom2 = plug, world frame).
    Positive pushes the plug out of the hole: +F_f while inserting, -F_f while extracting.
    It is the wrist force the robot would feel at constant speed (Liu & Chen 2023, Section 4:
    at steady sliding the transmitted force equals F_f).

    Timing pitfall: sensors are evaluated by mj_forward. Under RK4, ``mj_step`` evaluates them
    once, at the state at the START of the step (the RK4 stages skip sensors), so after an
    ``mj_step`` this value is one step old; call ``mj_forward`` first for the current state.
    """
    return float(axial_contact_forces(data.sensordata[None], data.site_xmat[ix.site_mouth][None], ix)[0])


def axial_contact_forces(sensordata: np.ndarray, mouth_xmat: np.ndarray, ix: Any) -> np.ndarray:
    """:func:`axial_contact_force` for recorded rows: sensordata (n, nsensordata), the mouth site's world
    rotation (n, 9, row-major; its column 1 is the hole's outward axis) [N]."""
    a = ix.sensor_contact
    f = sensordata[:, a + 1 : a + 4]
    out_axis = mouth_xmat[:, [1, 4, 7]]
    return np.where(sensordata[:, a] > 0, np.einsum("ij,ij->i", f, out_axis), 0.0)


class FrictionFixture:
    """Sets the pad clamp force and the hole lock from a :class:`FrictionProfile` and the plug state.

    Call :meth:`update` after ``mj_forward``: it reads sensors (pad contacts, the tip in the mouth frame),
    which ``mj_step`` under RK4 leaves one step old. The plant (sim/plant.py) calls it once per control step (about
    2 µs); events such as the jump depth and breakaway then fire within one step (0.02 mm at 20 mm/s).
    With a control period <= 10 ms the staircase error of the extraction slope term is at most
    slope * v * T = 100 * 0.02 * 0.01 = 0.02 N; the calibration rig calls it every physics step.

    The slip speed is a finite difference of the tip depth between successive updates (uses ``t``).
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
        self.mu = effective_pad_mu(model, ix)
        self.breakaway_speed = float(breakaway_speed)
        self._act = np.asarray(ix.act_clamp, dtype=int)
        self._sensor = int(ix.sensor_contact)
        self._forcerange = model.actuator_forcerange  # a view: writes act on the next step
        self._act0, self._act1 = int(self._act[0]), int(self._act[1])
        self._pad_sensors = (int(ix.sensor_pads[0]), int(ix.sensor_pads[1]))
        self._pad0, self._pad1 = self._pad_sensors
        self._tip_sensor = int(ix.sensor_tip_in_mouth)
        self._tip_y = self._tip_sensor + 1  # the mouth frame's y of the tip
        from .mjcf import _id

        self._lock = _id(model, mujoco.mjtObj.mjOBJ_TENDON, LOCK_TENDON, "tendon", model.ntendon)
        self._pads = (int(ix.geom_pads[0]), int(ix.geom_pads[1]))
        self._pad_condim = tuple(int(model.geom_condim[g]) for g in self._pads)
        self._noslip_iterations = int(model.opt.noslip_iterations)  # the MJCF's: the lock's noslip solve
        if self._noslip_iterations <= 0:
            raise ValueError("the hole lock needs noslip: set <option noslip_iterations> > 0 in the scene")
        # Soft stops [m]: open = the first keyframe's clamp ctrl (shallow lead-in; ``open_stop_m`` for a
        # model without keyframes), closed = the top of the clamps' ctrlrange.
        if open_stop_m is None:
            if not model.nkey:
                raise ValueError("the model has no keyframe to take the clamps' open stop from: pass open_stop_m")
            open_stop_m = model.key_ctrl[0, self._act]
        self._stop_open = np.array(open_stop_m, dtype=float)
        self._stop_closed = model.actuator_ctrlrange[self._act, 1].copy()
        self.reset_flags()

    # -- state -------------------------------------------------------------------------------
    def reset_flags(self) -> None:
        """Forget the events (a new scenario); the lock is released."""
        self._touched = False
        self._jumped = False
        self._broken = False
        self._out = False
        self._was_engaged = False
        self._was_stuck = False
        self._depth0 = 0.0
        self._prev: tuple[float, float] | None = None
        self.target_n = 0.0
        self._clamp_n = float(self._forcerange[self._act0, 1])  # the limit in force (update() tests saturation on it)
        self._closure = 0.0
        self._limit_set = False
        self._f_lock = 0.0  # the lock's frictionloss as last written [N] (the fixture is its only writer)
        self._set_lock(0.0)

    def reset(self, data: mujoco.MjData) -> None:
        """Start a scenario from ``data``'s current state (forwarded here once, lock released)."""
        self.reset_flags()
        mujoco.mj_forward(self.model, data)
        self._depth0 = self.depth(data)
        self._set_target(self._target(self._depth0), self._clamp_target(self._depth0), self._depth0, data)

    def depth(self, data: mujoco.MjData) -> float:
        """Plug-tip depth below the mouth [m], > 0 inside (the ``plug_tip_in_mouth`` sensor: -y in the mouth frame)."""
        return self._depth(data.sensordata)

    def _depth(self, sd: np.ndarray) -> float:
        return -float(sd[self._tip_y])

    def _engaged(self, sd: np.ndarray) -> bool:
        """The plug touches a pad (the ``pad_*_contact`` sensors; tests/test_friction.py checks them against the
        contact list)."""
        return bool(sd[self._pad0] > 0 or sd[self._pad1] > 0)

    def _target(self, depth: float) -> float:
        p = self.profile
        if p.kind == "none":
            return 0.0
        if p.kind == "constant":
            return p.kinetic_n
        if p.kind == "jump":
            return p.jump_n if self._jumped else p.kinetic_n
        # extraction
        if self._out:
            return 0.0
        if not self._broken:
            return p.static_n
        s = max(self._depth0 - depth, 0.0)
        return p.kinetic_n + p.slope_n_per_m * s

    def _clamp_target(self, depth: float) -> float:
        """Sliding friction [N] the clamps press for: the target, except before the 5.3 breakaway, where
        the lock holds the static limit and the pads press for the sliding level that follows it (so
        nothing jumps at the handover)."""
        p = self.profile
        if p.kind == "extraction" and not self._broken and not self._out:
            return p.kinetic_n + p.slope_n_per_m * max(self._depth0 - depth, 0.0)
        return self._target(depth)

    def _static_limit(self) -> float | None:
        """The static limit [N] of the current phase, or None where the profile has only sliding friction."""
        p = self.profile
        if p.kind == "jump" and self._jumped:
            return p.jump_n
        if p.kind == "extraction" and not self._broken and not self._out:
            return p.static_n
        return None

    def _set_lock(self, f_lock: float) -> bool:
        """Hole lock frictionloss [N]; while it is > 0 the pads are frictionless (condim 1) and the noslip
        solver runs (the scene's noslip_iterations), else condim as built and no noslip. Returns whether
        anything changed: these are position-stage settings (constraint rows), see :meth:`update`."""
        if f_lock == self._f_lock and self._limit_set:
            return False
        m = self.model
        m.tendon_frictionloss[self._lock] = self._f_lock = f_lock
        for g, c in zip(self._pads, self._pad_condim):
            m.geom_condim[g] = 1 if f_lock > 0.0 else c
        # noslip only while the lock holds: it is all it is for, and it costs ~8 % of a 5.1 run.
        m.opt.noslip_iterations = self._noslip_iterations if f_lock > 0.0 else 0
        self.locked = f_lock > 0.0
        return True

    def _set_target(self, target: float, clamp_target: float, depth: float, data: mujoco.MjData) -> None:
        """Report ``target`` [N]; the clamps press for ``clamp_target`` [N] of sliding friction, closed as
        :func:`clamp_closure` says at tip ``depth`` [m] (cap and soft stop)."""
        self.target_n = target
        x = clamp_closure(depth)
        limit = clamp_target * (CLAMP_OPEN_FRACTION + (1.0 - CLAMP_OPEN_FRACTION) * x) / (2.0 * self.mu)
        if x != self._closure or not self._limit_set:
            self._closure = x
            stop = self._stop_open + (self._stop_closed - self._stop_open) * x
            data.ctrl[self._act0] = stop[0]
            data.ctrl[self._act1] = stop[1]
        if limit == self._clamp_n and self._limit_set:
            return
        self._clamp_n = limit
        self._forcerange[self._act0, 1] = limit
        self._forcerange[self._act1, 1] = limit
        self._limit_set = True

    def update(self, data: mujoco.MjData, t: float) -> FrictionState:
        """Advance the event logic on ``data`` at time ``t`` [s] and write the clamp force limit.

        Reads sensors: call it after ``mj_forward`` (under RK4, ``mj_step`` leaves them one step old).
        """
        sd = data.sensordata
        depth = -float(sd[self._tip_y])  # as :meth:`depth`, inline: this runs every control step
        prev = self._prev
        speed = 0.0 if prev is None or t <= prev[1] else (depth - prev[0]) / (t - prev[1])
        self._prev = (depth, t)
        engaged = bool(sd[self._pad0] > 0 or sd[self._pad1] > 0)  # as :meth:`_engaged`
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
        # Out only when the tip has cleared the pads (a momentary contact loss at breakaway is not it).
        if not engaged and depth < PLUG_OUT_DEPTH_M and self._broken and not self._out and kind == "extraction":
            self._out = True
            events.append("plug out")
        self._was_engaged, self._was_stuck = engaged, stuck
        sat = True
        if engaged:
            n_prev = self._clamp_n * (1.0 - 1e-6)  # the limit written last step (_set_target)
            force = data.actuator_force
            sat = bool(force[self._act0] >= n_prev and force[self._act1] >= n_prev)
        self._set_target(self._target(depth), self._clamp_target(depth), depth, data)
        static = self._static_limit()
        lock = static is not None and stuck
        lock_n = self._lock_force(data) if self.locked else 0.0  # the lock of this state's constraint solve
        if self._set_lock(static if static is not None and lock else 0.0):
            # The constraint rows (and noslip's arrays) are built in mj_forward's position stage, which a
            # caller skipping to the acceleration stage (the plant's split step) would reuse: rebuild them for this
            # state now. A few times per run.
            mujoco.mj_forward(self.model, data)
        return FrictionState(self.target_n, depth, engaged, stuck, speed, events, sat, lock, lock_n)

    def _lock_force(self, data: mujoco.MjData) -> float:
        """The hole lock's frictional force on the plug along the hole's outward axis [N], from its constraint row.
        The tendon runs from an anchor on the hole axis below the floor to the tip, so its length grows as the plug
        goes out and a positive row force pushes the tip out (measured: it opposes the wrist's push in 5.2's hold
        and its pull in 5.3's, equal and opposite to the wrist force at rest; tests/test_verdicts.py)."""
        rows = np.flatnonzero((data.efc_type == _TENDON_FRICTION) & (data.efc_id == self._lock))
        return float(data.efc_force[rows[0]]) if rows.size else 0.0
