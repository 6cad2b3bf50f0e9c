"""The spatial plant: the ground-truth spatial robot of one scenario in MuJoCo (``models/spatial_robot``).

The spatial counterpart of :mod:`spacerobot_mj.sim.plant`, with the same calls each control step:

- :meth:`SpatialPlant.observe`: what the robot senses (carrier attitude and body rates, the six joints, the wrist
  force/torque sensor): a :class:`~spacerobot_mj.controllers.spatial_interface.SpatialObservation`;
- :meth:`SpatialPlant.actuate`: the nine commanded torques clipped to the actuators' ``ctrlrange`` into ``ctrl``
  (the attitude motors on the free joint's rotational DOFs, the arm's joint motors: torques reach MuJoCo only
  through actuators), then the hole's friction fixture (:mod:`spacerobot_mj.sim.spatial_friction`) and the
  force-limit watch;
- :meth:`SpatialPlant.step`: ``mj_step`` for one control period, then ``mj_forward`` (under RK4 ``mj_step``
  leaves the derived quantities one stage old); MuJoCo's warnings, the force limit and persistent saturation raise
  :class:`~spacerobot_mj.sim.plant.PhysicsError` naming the step.

:meth:`SpatialPlant.truth_pose` and :meth:`SpatialPlant.momentum` are the ground truth the run records (never
given to a controller).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..controllers.spatial_interface import SpatialObservation
from ..model.spatial_params import SPATIAL_TABLE1
from .friction import FrictionProfile, FrictionState
from .plant import FORCE_LIMIT_S, SATURATION_S, ForceLimitError, PhysicsError
from .spatial_friction import SpatialFrictionFixture
from .spatial_model import EXTRACTION_DEPTH_M, close_grasp, load_spatial_model, momentum, place_plug_in_hole

__all__ = ["SpatialPlant", "initial_arm_angles"]


def initial_arm_angles(q_theta: tuple[float, float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The carrier quaternion (w, x, y, z) and the six arm angles [rad] of a scenario's planar ``initial_q_theta``
    [theta0, theta1, theta2, theta3]: a turn by -theta0 about z, the pitch joints theta1..3, yaw and rolls 0."""
    th0, th1, th2, th3 = (float(v) for v in q_theta)
    quat = np.array([math.cos(th0 / 2), 0.0, 0.0, -math.sin(th0 / 2)])
    return quat, np.array([0.0, th1, th2, 0.0, th3, 0.0])


class SpatialPlant:
    """One spatial scenario's ground truth. Attributes: ``model``, ``data``, ``ix``
    (:class:`~spacerobot_mj.sim.spatial_model.SpatialIndex`), ``truth`` (the parameter set the MJCF is written
    from), ``fixture``, ``events`` [(t [s], level, text)], ``ctrl_lo``/``ctrl_hi`` [N·m], ``k`` (control steps
    integrated), ``grasped``."""

    def __init__(self, scenario) -> None:
        self.scenario = sc = scenario
        self.model, self.ix = load_spatial_model(sc.variant)
        m, ix = self.model, self.ix
        m.opt.timestep = sc.physics_dt_s
        self.data = mujoco.MjData(m)
        self.truth = SPATIAL_TABLE1
        self.fixture = SpatialFrictionFixture(m, ix, FrictionProfile.from_dict(sc.friction))
        self.ctrl_lo = m.actuator_ctrlrange[ix.act_robot, 0].copy()
        self.ctrl_hi = m.actuator_ctrlrange[ix.act_robot, 1].copy()
        self.substeps, self.dt = sc.substeps, sc.control_dt_s
        self._limit2 = sc.force_limit_n**2
        act = ix.act_robot
        contiguous = bool(np.array_equal(act, np.arange(act[0], act[0] + act.size)))
        self._act = slice(int(act[0]), int(act[0]) + act.size) if contiguous else act
        self._ctrl, self._sd = self.data.ctrl, self.data.sensordata  # views of the one MjData (stable)
        self._warnings = self.data.warning.number
        self._contact = int(ix.sensor_contact)
        self.events: list[tuple[float, str, str]] = []
        self.reset()

    # -- setup -------------------------------------------------------------------------------
    def reset(self) -> None:
        """The scenario's initial state: the keyframe, the initial pose, the free plug in the hole (extraction)."""
        m, d, ix = self.model, self.data, self.ix
        mujoco.mj_resetDataKeyframe(m, d, 0)
        quat, arm = initial_arm_angles(self.scenario.initial_q_theta)
        d.qpos[ix.qpos_free[3:7]] = quat
        d.qpos[ix.qpos_arm] = arm
        mujoco.mj_forward(m, d)
        if ix.variant == "extraction":
            place_plug_in_hole(m, d, ix, EXTRACTION_DEPTH_M)
        self.fixture.reset(d)
        self.events.clear()
        self.k = 0
        self.grasped = False
        self.fixture_state: FrictionState | None = None
        self._full_step = False
        self._saturated = self._over = 0
        self.P0 = self.momentum().copy()

    @property
    def time(self) -> float:
        """The simulated time of the current step [s]."""
        return self.k * self.dt

    def event(self, level: str, text: str, t: float | None = None) -> None:
        self.events.append((self.time if t is None else t, level, text))

    # -- the loop's calls --------------------------------------------------------------------
    def observe(self) -> SpatialObservation:
        """What the robot senses now (fresh arrays)."""
        d, ix = self.data, self.ix
        fw, tw = ix.sensor_wrist_force, ix.sensor_wrist_torque
        return SpatialObservation(
            t=self.time,
            carrier_quat=d.qpos[ix.qpos_free[3:7]].copy(),
            carrier_rate=d.qvel[ix.dof_free[3:6]].copy(),
            q_arm=d.qpos[ix.qpos_arm].copy(),
            qd_arm=d.qvel[ix.dof_arm].copy(),
            wrist_force=d.sensordata[fw : fw + 3].copy(),
            wrist_torque=d.sensordata[tw : tw + 3].copy(),
        )

    def actuate(self, tau_cmd: np.ndarray) -> np.ndarray:
        """Write ``clip(tau_cmd)`` [N·m] into the robot's nine actuators, run the fixture, watch the force limit;
        returns the applied torques. A non-finite torque raises :class:`PhysicsError`."""
        k, t = self.k, self.time
        if not np.isfinite(tau_cmd).all():
            raise PhysicsError(f"controller returned non-finite torque at step {k}, t = {t:.3f} s")
        tau = np.minimum(np.maximum(tau_cmd, self.ctrl_lo), self.ctrl_hi)  # np.clip's values, a third of its cost
        self._saturated = self._saturated + 1 if (tau != tau_cmd).any() else 0
        self._ctrl[self._act] = tau
        fr = self.fixture.update(self.data, t)
        self.fixture_state = fr
        for e in fr.events:
            self.event("INFO", e, t)
        sd, c = self._sd, self._contact
        fx, fy, fz = float(sd[c + 1]), float(sd[c + 2]), float(sd[c + 3])
        f2 = fx * fx + fy * fy + fz * fz  # the sum of squares in numpy's order
        self._over = self._over + 1 if f2 > self._limit2 else 0
        return tau

    def step(self) -> None:
        """Integrate one control period, check for divergence, go on to the next step."""
        m, d = self.model, self.data
        mujoco.mj_step(m, d, self.substeps)
        mujoco.mj_forward(m, d)
        self._check(self.k, self.time)
        self.k += 1

    def grasp(self) -> None:
        """Close the extraction grasp (a weld gripper-plug in their pose of this instant)."""
        close_grasp(self.model, self.data, self.ix)
        self.grasped = True
        self.event("INFO", "grasp closed")

    # -- ground truth ------------------------------------------------------------------------
    def momentum(self) -> np.ndarray:
        """Linear momentum of the whole free-floating system, world frame [kg·m/s]."""
        return momentum(self.model, self.data, self.ix)

    def truth_pose(self, tracked: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The carrier's attitude R0 (3x3, world), the tracked site's position from O1 in the carrier frame [m]
        and its orientation in the carrier frame (3x3), from MuJoCo's sites."""
        d, ix = self.data, self.ix
        R0 = d.xmat[ix.body_carrier].reshape(3, 3)
        site = ix.site_tip if tracked == "plug_tip" else ix.site_gripper
        p = R0.T @ (d.site_xpos[site] - d.site_xpos[ix.site_o1])
        R = R0.T @ d.site_xmat[site].reshape(3, 3)
        return R0.copy(), p, R

    def twist_in_carrier(self, tracked: str) -> tuple[np.ndarray, np.ndarray]:
        """The tracked site's velocity relative to the carrier frame, in that frame [m/s, rad/s] (the rate of
        :meth:`truth_pose`'s p and R), from MuJoCo's Jacobians."""
        m, d, ix = self.model, self.data, self.ix
        site = ix.site_tip if tracked == "plug_tip" else ix.site_gripper
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp, jr, site)
        v_site, w_site = jp @ d.qvel, jr @ d.qvel
        jp0, jr0 = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        mujoco.mj_jacSite(m, d, jp0, jr0, ix.site_o1)
        v_o1, w0 = jp0 @ d.qvel, jr0 @ d.qvel
        R0 = d.xmat[ix.body_carrier].reshape(3, 3)
        r = d.site_xpos[site] - d.site_xpos[ix.site_o1]
        return R0.T @ (v_site - v_o1 - np.cross(w0, r)), R0.T @ (w_site - w0)

    # -- internals ---------------------------------------------------------------------------
    def _check(self, k: int, t: float) -> None:
        w = self._warnings
        if w.any():
            name = mujoco.mjtWarning(int(np.flatnonzero(w)[0])).name
            raise PhysicsError(f"simulation diverged: MuJoCo warning {name} at step {k}, t = {t:.3f} s")
        if self._over * self.dt > FORCE_LIMIT_S:
            raise ForceLimitError(f"contact force above the force limit {self.scenario.force_limit_n} N for more "
                                  f"than {FORCE_LIMIT_S} s at step {k}, t = {t:.3f} s")  # fmt: skip
        if self._saturated * self.dt > SATURATION_S:
            raise PhysicsError(f"torques saturated for more than {SATURATION_S:g} s at step {k}, t = {t:.3f} s")
