"""The plant: the ground-truth robot of one scenario in MuJoCo (MjModel + MjData + the resolved index).

What the loop asks of it, in order, each control step:

- :meth:`Plant.observe`: what a real robot senses (joint angles and rates, the wrist force/torque sensor);
  the plant counts its control steps (:attr:`Plant.k`, :attr:`Plant.time`): none of its calls takes the step or
  the time;
- :meth:`Plant.actuate`: the commanded torques, clipped to the actuators' ``ctrlrange`` into ``ctrl``, then the
  hole fixture (the scripted friction's clamp force, its events) and the force-limit watch;
- :meth:`Plant.step`: ``mj_step`` for one control period, split so that its first forward pass (which
  :meth:`observe` already read) is not done twice; bit-identical to ``mj_step`` for every integrator
  (tests/test_plant.py); then the divergence checks (:class:`PhysicsError`).

The grasp of the extraction (joint equalities, :meth:`Plant.grasp`) and the fixture's events go to
:attr:`Plant.events`. The plant computes no recorded channel: the recorder reads its MjData.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..controllers.interface import Observation
from ..model._jit import njit
from .friction import FULL_ENGAGEMENT_DEPTH_M, FrictionFixture, FrictionState
from .mjcf import ModelIndex, load_plant_model, truth_params
from .spec import PlantSpec

__all__ = [
    "ForceLimitError",
    "PhysicsError",
    "Plant",
    "integrator_stage",
    "split_step",
    "CLAMP_WARN_S",
    "FORCE_LIMIT_S",
    "SATURATION_S",
]

CLAMP_WARN_S = 0.05  # an engaged clamp below its target for longer than this is reported [s]
FORCE_LIMIT_S = 0.05  # contact force above the scenario's force limit for longer than this stops the run [s]
SATURATION_S = 1.0  # torques clipped for longer than this stops the run [s]


class PhysicsError(RuntimeError):
    """The simulation diverged (NaN/inf, MuJoCo warning), exceeded the force limit, or saturated."""


class ForceLimitError(PhysicsError):
    """The net contact force on the plug stayed above the scenario's force limit (a jam, a wedge, a crash)."""


def _as_index(idx) -> slice | np.ndarray:
    """A contiguous index array as a slice (views, cheaper per step), else the array."""
    a = np.asarray(idx, dtype=int)
    if a.size and np.array_equal(a, np.arange(a[0], a[0] + a.size)):
        return slice(int(a[0]), int(a[0]) + a.size)
    return a


@njit
def clip_kernel(tau_cmd: np.ndarray, lo: np.ndarray, hi: np.ndarray, tau: np.ndarray) -> bool:
    """tau = clip(tau_cmd, lo, hi); True if any channel was clipped (or is not finite)."""
    hit = False
    for i in range(tau_cmd.size):
        v = tau_cmd[i]
        if not math.isfinite(v):
            return True
        if v < lo[i]:
            v, hit = lo[i], True
        elif v > hi[i]:
            v, hit = hi[i], True
        tau[i] = v
    return hit


#: mj_step's integration stage per integrator (after its forward pass), as MuJoCo's mj_step calls it.
_INTEGRATE = {
    mujoco.mjtIntegrator.mjINT_EULER: lambda m, d: mujoco.mj_Euler(m, d),
    mujoco.mjtIntegrator.mjINT_RK4: lambda m, d: mujoco.mj_RungeKutta(m, d, 4),
    mujoco.mjtIntegrator.mjINT_IMPLICIT: lambda m, d: mujoco.mj_implicit(m, d),
    mujoco.mjtIntegrator.mjINT_IMPLICITFAST: lambda m, d: mujoco.mj_implicit(m, d),
}


def integrator_stage(model: mujoco.MjModel):
    """The integration stage ``mj_step`` runs for ``model.opt.integrator`` (after its forward pass)."""
    integrator = mujoco.mjtIntegrator(int(model.opt.integrator))
    if integrator not in _INTEGRATE:
        raise ValueError(f"integrator {integrator.name} is not supported by the plant's split step")
    return _INTEGRATE[integrator]


def split_step(m: mujoco.MjModel, d: mujoco.MjData, substeps: int, stage=None) -> None:
    """``mj_step(m, d, substeps)`` without its first ``mj_forward``, which the loop already did; then ``mj_forward``.

    ``d`` holds the full forward pass of this state (with the previous torque: what the sensors read); only the
    acceleration stage depends on the torque just written, so it is redone (``mj_forwardSkip`` past the velocity
    stage) before the model's integrator (``stage``, :func:`integrator_stage`), called as ``mj_step`` calls it.
    MuJoCo's bad-value checks run as in mj_step: acceleration after the forward pass, position and velocity on the
    new state (mj_step checks those before its next step). The closing ``mj_forward`` makes sensors describe the
    new state. Bit-identical to ``mj_step`` + ``mj_forward`` for every integrator (tests/test_plant.py).
    """
    mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_VEL, 1)
    mujoco.mj_checkAcc(m, d)
    (stage or integrator_stage(m))(m, d)
    if substeps > 1:
        mujoco.mj_step(m, d, substeps - 1)
    mujoco.mj_checkPos(m, d)
    mujoco.mj_checkVel(m, d)
    mujoco.mj_forward(m, d)


class Plant:
    """One scenario's ground truth. Attributes: ``model``, ``data``, ``ix`` (:class:`ModelIndex`), ``truth`` (the
    MJCF's parameter set), ``fixture``, ``events`` [(t [s], level, text)], ``ctrl_lo``/``ctrl_hi`` [N·m]."""

    def __init__(self, spec: PlantSpec):
        self.spec = spec
        self.model, self.ix = load_plant_model(spec)
        m, ix = self.model, self.ix
        m.opt.timestep = spec.physics_dt_s
        self._integrate_stage = integrator_stage(m)
        self.data = mujoco.MjData(m)
        self.truth = truth_params(m)
        if spec.variant == "clearance":  # MuJoCo's contact alone: the fixture only watches
            self.fixture: FrictionFixture | ClearanceWatch = ClearanceWatch(m, ix)
        else:
            self.fixture = FrictionFixture(m, ix, spec.friction)
        self.ctrl_lo = m.actuator_ctrlrange[ix.act_robot, 0].copy()
        self.ctrl_hi = m.actuator_ctrlrange[ix.act_robot, 1].copy()
        self.substeps = spec.substeps
        self.dt = spec.control_dt_s
        self.events: list[tuple[float, str, str]] = []
        self._q_ix, self._dof_ix = _as_index(ix.qpos_theta), _as_index(ix.dof_theta)
        self._wf = slice(ix.sensor_wrist_force, ix.sensor_wrist_force + 2)
        self._wt = ix.sensor_wrist_torque + 2
        self._c = ix.sensor_contact
        self._limit2 = spec.force_limit_n**2  # [N^2]: the force-limit watch compares |F|^2
        self._act_ix = _as_index(ix.act_robot)
        self.reset()

    # -- setup -------------------------------------------------------------------------------
    def reset(self) -> None:
        """The scenario's initial state: keyframe, initial q_theta, the free plug in the hole (extraction)."""
        m, d, ix = self.model, self.data, self.ix
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qpos[ix.qpos_theta] = self.spec.initial_q_theta
        if ix.qpos_release.size:
            d.qpos[ix.qpos_release] = _plug_release_qpos(m, d, ix)
        mujoco.mj_forward(m, d)
        self.fixture.reset(d)
        self.events.clear()
        self.k = 0  # control steps integrated: the step the next observe/actuate belong to
        self.grasped = False
        self.fixture_state: FrictionState | None = None
        self._full_step = False
        self._saturated = 0
        self._clamp_warned = False
        self._unsat = 0
        self._over = 0
        # Views of data's arrays (MjData buffers never move), read or written every step.
        self._v_qpos, self._v_qvel, self._v_sens = d.qpos, d.qvel, d.sensordata
        self._v_ctrl = d.ctrl[self._act_ix]
        if not np.shares_memory(self._v_ctrl, d.ctrl):
            raise ValueError("the robot's actuators must be contiguous in the model (ctrl is written through a view)")
        # MuJoCo's warning counters (a view of data.warning); all zero as bytes while nothing went wrong, which is
        # the cheapest test per step (tobytes of 7 ints: 0.25 µs; ndarray.any: 1.5 µs).
        self._v_warnings = d.warning.number
        self._no_warnings = bytes(self._v_warnings.nbytes)

    @property
    def time(self) -> float:
        """The simulated time of the current step [s]: :attr:`k` control periods."""
        return self.k * self.dt

    def event(self, level: str, text: str, t: float | None = None) -> None:
        """Record an event at ``t`` [s] (default: now, :attr:`time`)."""
        self.events.append((self.time if t is None else t, level, text))

    # -- the loop's calls --------------------------------------------------------------------
    def observe(self, obs: Observation) -> Observation:
        """Fill ``obs`` with the true sensor values at this step (fresh arrays each step) and return it."""
        sd = self._v_sens
        obs.t = self.time
        obs.q_theta = self._v_qpos[self._q_ix].copy()
        obs.q_theta_dot = self._v_qvel[self._dof_ix].copy()
        obs.wrist_force = sd[self._wf].copy()
        obs.wrist_torque = float(sd[self._wt])
        return obs

    def actuate(self, tau_cmd: np.ndarray, limited: bool = False) -> FrictionState:
        """Write ``clip(tau_cmd)`` into the robot's actuators; run the hole fixture on this state; watch the force
        limit. ``limited``: an actuator model upstream clipped the command (counts as saturation). Raises
        :class:`PhysicsError` on a non-finite torque."""
        k, t = self.k, self.time
        if clip_kernel(tau_cmd, self.ctrl_lo, self.ctrl_hi, self._v_ctrl) or limited:
            if not math.isfinite(float(tau_cmd.sum())):
                raise PhysicsError(f"controller returned non-finite torque at step {k}, t = {t:.3f} s")
            self._saturated += 1
        else:
            self._saturated = 0
        fr = self.fixture.update(self.data, t)
        self.fixture_state = fr
        if fr.events:
            for e in fr.events:
                self.event("INFO", e, t)
        # Below target while fully engaged (the nose ramp-in at entry and exit is expected).
        if not fr.clamp_saturated and fr.depth_m >= FULL_ENGAGEMENT_DEPTH_M:
            self._unsat += 1
            if self._unsat * self.dt > CLAMP_WARN_S and not self._clamp_warned:
                self._clamp_warned = True
                self.event("WARNING", "hole clamp not saturated: friction below its target (docs/contact.md)", t)
        else:
            self._unsat = 0
        sd, c = self._v_sens, self._c
        f2 = float(sd[c + 1]) ** 2 + float(sd[c + 2]) ** 2 + float(sd[c + 3]) ** 2
        self._over = self._over + 1 if f2 > self._limit2 else 0
        return fr

    def step(self) -> None:
        """Integrate one control period (:attr:`substeps` physics steps), check for divergence, and go on to the
        next step."""
        self._integrate(self.substeps)
        self._check(self.k, self.time)
        self.k += 1

    def grasp(self) -> None:
        """Close the extraction grasp: lock the release joints where they are (joint equalities)."""
        m, d, ix = self.model, self.data, self.ix
        for eq, adr in zip(ix.eq_grasp, ix.qpos_release):
            m.eq_data[eq, 0] = d.qpos[adr]  # joint1 = polycoef[0]: lock where it is
            d.eq_active[eq] = 1
        self.grasped = True
        self._full_step = True  # the constraints changed: this step's forward pass is redone whole
        self.event("INFO", "grasp closed")

    def momentum(self) -> np.ndarray:
        """Linear momentum of the whole free-floating system [kg·m/s] (the carrier's subtree)."""
        ix = self.ix
        return self.model.body_subtreemass[ix.body_carrier] * self.data.subtree_linvel[ix.body_carrier, :2]

    # -- internals ---------------------------------------------------------------------------
    def _integrate(self, substeps: int) -> None:
        """:func:`split_step`, or a whole ``mj_step`` on a step that changed the model's constraints (the grasp:
        equalities are built in the position stage, so this step's forward pass is redone whole)."""
        m, d = self.model, self.data
        if self._full_step:
            self._full_step = False
            mujoco.mj_step(m, d, substeps)
            mujoco.mj_forward(m, d)
            return
        split_step(m, d, substeps, self._integrate_stage)

    def _check(self, k: int, t: float) -> None:
        if self._v_warnings.tobytes() != self._no_warnings:
            counts = self._v_warnings
            name = mujoco.mjtWarning(int(np.flatnonzero(counts)[0])).name
            bad_state = name in ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")
            detail = " (NaN/inf or huge state)" if bad_state else ""
            raise PhysicsError(f"simulation diverged: MuJoCo warning {name}{detail} at step {k}, t = {t:.3f} s")
        if self._over * self.dt > FORCE_LIMIT_S:
            raise ForceLimitError(
                f"contact force above the force limit {self.spec.force_limit_n} N for more than "
                f"{FORCE_LIMIT_S} s at step {k}, t = {t:.3f} s"
            )
        if self._saturated * self.dt > SATURATION_S:
            raise PhysicsError(f"torques saturated for more than {SATURATION_S:g} s at step {k}, t = {t:.3f} s")


class ClearanceWatch:
    """The clearance hole's stand-in for the pad fixture: it sets nothing (the friction is MuJoCo's contact alone)
    and reports the plug's state each control step as the loop expects (``reset(d)``, ``update(d, t)``)."""

    def __init__(self, model: mujoco.MjModel, ix) -> None:
        self._contact = int(ix.sensor_contact)
        self._tip = int(ix.sensor_tip_in_mouth)
        self.reset_flags()

    def reset_flags(self) -> None:
        self._touched = False
        self._prev: tuple[float, float] | None = None

    def reset(self, data: mujoco.MjData) -> None:
        """Start a scenario (``data`` is forwarded by the plant)."""
        self.reset_flags()

    def depth(self, data: mujoco.MjData) -> float:
        """Plug-tip depth below the mouth [m], > 0 inside."""
        return -float(data.sensordata[self._tip + 1])

    def update(self, data: mujoco.MjData, t: float):
        sd = data.sensordata
        depth = -float(sd[self._tip + 1])
        prev = self._prev
        speed = 0.0 if prev is None or t <= prev[1] else (depth - prev[0]) / (t - prev[1])
        self._prev = (depth, t)
        touching = bool(sd[self._contact] > 0)
        events = []
        if touching and not self._touched:
            self._touched = True
            events.append("first contact")
        return FrictionState(0.0, depth, touching, touching and abs(speed) < 1e-3, speed, events, True)


def _plug_release_qpos(model: mujoco.MjModel, data: mujoco.MjData, ix: ModelIndex) -> np.ndarray:
    """Release-joint qpos that puts the free plug in the hole, tip 0.05 m deep (extraction 5.3)."""
    mujoco.mj_kinematics(model, data)
    # Desired plug frame (origin = grasp point) in world: 0.05 m above the mouth, pointing down.
    mouth = data.site_xpos[ix.site_mouth, :2]
    Rm = data.site_xmat[ix.site_mouth].reshape(3, 3)[:2, :2]
    origin = mouth + Rm @ np.array([0.0, 0.05])
    # Reference frame of the release joints: the plug body frame at zero release qpos.
    R3 = data.xmat[ix.body_link3].reshape(3, 3)[:2, :2]
    p_ref = data.xpos[ix.body_link3, :2] + R3 @ model.body_pos[ix.body_plug, :2]
    d = R3.T @ (origin - p_ref)
    # Plug +y must point along the hole's -y: clockwise angle from the reference frame's +y.
    want = Rm @ np.array([0.0, -1.0])
    ref_y = R3 @ np.array([0.0, 1.0])
    ang = math.atan2(ref_y[0] * want[1] - ref_y[1] * want[0], ref_y @ want)  # ccw angle ref_y -> want
    return np.array([d[0], d[1], -ang])
