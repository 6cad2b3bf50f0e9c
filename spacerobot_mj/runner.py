"""The run loop: scenario -> ground truth + controller -> a recorded trajectory (STYLE.md rule 3).

observe (sensors a real robot has) -> reference -> controller -> actuators -> friction fixture ->
``mj_step(model, data, substeps)``. Sinks (MCAP, video) are fed by the loop; nothing is computed
in them. Divergence raises :class:`PhysicsError` with the step and time.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .controllers import make_controller
from .controllers.base import Observation, wrist_force_in_carrier
from .model import TABLE1, plug_kinematics, plug_pose
from .model.params import RobotParams
from .reference import ReferenceGenerator
from .scenario import Scenario
from .sim import load_model, truth_params
from .sim.friction import FULL_ENGAGEMENT_DEPTH_M, FrictionFixture, FrictionProfile, axial_contact_force

__all__ = ["PhysicsError", "Trajectory", "RunResult", "Simulation", "run"]


class PhysicsError(RuntimeError):
    """The simulation diverged (NaN/inf, MuJoCo warning, persistent saturation)."""


CLAMP_WARN_S = 0.05  # an engaged clamp below its target for longer than this is reported [s]
JAM_S = 0.05  # contact force above the scenario's force limit for longer than this stops the run [s]

#: recorded channels: name -> width
CHANNELS = {
    "t": 1, "stage": 1, "X": 4, "X_d": 4, "X_c": 4, "X_dot": 4, "F_yd": 1, "F_meas": 1, "F_contact": 1,
    "F_virtual": 1, "F_friction_target": 1, "plug_depth": 1, "tau": 4, "tau_cmd": 4, "W_norm": 4, "V": 1,
    "momentum": 2, "q": 4, "qd": 4, "contact_norm": 1, "plug_speed": 1, "engaged": 1, "X_d_dot": 4,
}  # fmt: skip


@dataclass
class Trajectory:
    """Preallocated arrays, one row per control step (the data flowing to metrics and plots)."""

    n: int
    data: dict[str, np.ndarray] = field(default_factory=dict)
    length: int = 0

    def __post_init__(self) -> None:
        self.data = {k: np.full((self.n, w) if w > 1 else self.n, np.nan) for k, w in CHANNELS.items()}

    def __getitem__(self, k: str) -> np.ndarray:
        return self.data[k][: self.length]

    def trimmed(self) -> dict[str, np.ndarray]:
        return {k: v[: self.length] for k, v in self.data.items()}


@dataclass
class RunResult:
    scenario: Scenario
    controller: str
    seed: int
    traj: Trajectory
    status: str  # "ok", "diverged", "interrupted"
    message: str
    wall_time_s: float
    events: list[tuple[float, str, str]]
    belief: RobotParams
    truth: RobotParams
    qpos: np.ndarray


def _plug_release_qpos(model, data, ix, scenario: Scenario) -> np.ndarray:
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


class Simulation:
    """One scenario on the ground truth with one controller. ``step()`` advances a control step."""

    def __init__(self, scenario: Scenario, controller: str | None = None, seed: int | None = None):
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else seed
        self.rng = np.random.default_rng(self.seed)
        self.model, self.ix = load_model(scenario.variant)
        m, ix = self.model, self.ix
        m.opt.timestep = scenario.physics_dt_s
        self.data = mujoco.MjData(m)
        self.truth = truth_params(m)
        unc = scenario.uncertainty
        self.belief = TABLE1.perturbed(
            carrier_mass_scale=unc["carrier_mass_scale"],
            payload_mass_scale=unc["payload_mass_scale"],
            link3_com_shift=unc["link3_com_shift_m"],
        )
        self.controller_name = controller or scenario.controller
        self.controller = make_controller(
            self.controller_name, self.belief, self.truth, scenario.control_dt_s,
            scenario.controller_options if controller in (None, scenario.controller) else {},
        )  # fmt: skip
        self.fixture = FrictionFixture(m, ix, FrictionProfile.from_dict(scenario.friction))
        self._truth_sets = {(h, t): self.truth.for_task(h, t) for h in (True, False) for t in ("plug_tip", "gripper")}
        self.ctrl_lo = m.actuator_ctrlrange[ix.act_robot, 0].copy()
        self.ctrl_hi = m.actuator_ctrlrange[ix.act_robot, 1].copy()
        self.n_steps = round(scenario.duration_s / scenario.control_dt_s) + 1
        self.traj = Trajectory(self.n_steps)
        self.qpos_log = np.full((self.n_steps, m.nq), np.nan)  # full ground-truth state, for re-rendering
        self.events: list[tuple[float, str, str]] = []
        self.k = 0
        self._grasped = False
        self._saturated = 0
        self._clamp_warned = False
        self._unsat = 0
        self._over = 0
        self._reset()

    # -- setup -------------------------------------------------------------------------------
    def _reset(self) -> None:
        m, d, ix = self.model, self.data, self.ix
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qpos[ix.qpos_theta] = self.scenario.initial_q_theta
        if ix.qpos_release.size:
            d.qpos[ix.qpos_release] = _plug_release_qpos(m, d, ix, self.scenario)
        mujoco.mj_forward(m, d)
        self.controller.reset()
        self.fixture.reset(d)
        self.P0 = self._momentum().copy()
        s0 = self.scenario.stages[0]
        X0 = plug_pose(self._truth_sets[(s0.holding, s0.tracked)], d.qpos[ix.qpos_theta])
        self.reference = ReferenceGenerator(self.scenario, X0)
        self._stage = -1

    def _hole_out(self, d) -> np.ndarray:
        return d.site_xmat[self.ix.site_mouth].reshape(3, 3)[:2, 1]

    def _momentum(self) -> np.ndarray:
        ix = self.ix
        return self.model.body_subtreemass[ix.body_carrier] * self.data.subtree_linvel[ix.body_carrier, :2]

    def event(self, t: float, level: str, text: str) -> None:
        self.events.append((t, level, text))

    # -- loop --------------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.k >= self.n_steps

    def step(self) -> int:
        """One control step; returns the index of the recorded row."""
        m, d, ix, sc = self.model, self.data, self.ix, self.scenario
        k = self.k
        t = k * sc.control_dt_s
        ref = self.reference(t)
        stage = sc.stages[ref.stage_index]
        if ref.stage_index != self._stage:
            self._stage = ref.stage_index
            self.event(t, "INFO", f"stage {ref.stage_index} '{stage.name}' starts")
            if stage.grasp and not self._grasped:
                self._grasp(t)
        q = d.qpos[ix.qpos_theta].copy()
        qd = d.qvel[ix.dof_theta].copy()
        fw = d.sensordata[ix.sensor_wrist_force : ix.sensor_wrist_force + 2].copy()
        mw = float(d.sensordata[ix.sensor_wrist_torque + 2])
        sensed = fw + (self.rng.normal(0.0, sc.wrist_noise_n, 2) if sc.wrist_noise_n > 0 else 0.0)
        obs = Observation(t=t, q_theta=q, q_theta_dot=qd, wrist_force=sensed, wrist_torque=mw)
        tau_cmd = self.controller.compute(obs, ref)
        if not math.isfinite(float(tau_cmd.sum())):
            raise PhysicsError(f"controller returned non-finite torque at step {k}, t = {t:.3f} s")
        tau = np.minimum(np.maximum(tau_cmd, self.ctrl_lo), self.ctrl_hi)
        self._saturated = self._saturated + 1 if (tau != tau_cmd).any() else 0
        d.ctrl[ix.act_robot] = tau
        fr = self.fixture.update(d, t)
        for e in fr.events:
            self.event(t, "INFO", e)
        # Below target while fully engaged (the nose ramp-in at entry and exit is expected).
        short = not fr.clamp_saturated and fr.depth_m >= FULL_ENGAGEMENT_DEPTH_M
        self._unsat = self._unsat + 1 if short else 0
        if self._unsat * sc.control_dt_s > CLAMP_WARN_S and not self._clamp_warned:
            self._clamp_warned = True
            self.event(t, "WARNING", "hole clamp not saturated: friction below its target (docs/contact.md)")

        # Record ground truth at this step (before integrating it).
        tp = self._truth_sets[(ref.holding, ref.tracked)]
        X, J, J_dot = plug_kinematics(tp, q, qd)
        X_dot = J @ qd
        X_ddot = J @ d.qacc[ix.dof_theta] + J_dot @ qd
        n = ref.axis
        f_c = wrist_force_in_carrier(fw, X[3])
        adm = self.controller.admittance
        F_virtual = float(n @ (adm.M_Bt * (X_ddot - ref.X_d_ddot) + adm.B_Bt * (X_dot - ref.X_d_dot)
                               + adm.K_Bt * (X - ref.X_d)))  # fmt: skip
        R0 = d.xmat[ix.body_carrier].reshape(3, 3)
        axis_world = R0[:, :2] @ np.array([n[1], n[2]])  # carrier x, y in MuJoCo == paper axes
        st = self.controller.state()
        T = self.traj.data
        T["t"][k] = t
        T["stage"][k] = ref.stage_index
        T["X"][k] = X
        T["X_dot"][k] = X_dot
        T["X_d"][k] = ref.X_d
        T["X_d_dot"][k] = ref.X_d_dot
        T["X_c"][k] = self.controller.X_c
        T["F_yd"][k] = ref.F_yd
        T["F_meas"][k] = f_c @ n[1:3]
        # Contact force on the plug along the task axis n (the sensor's hole axis is outward = -n for insertion).
        T["F_contact"][k] = axial_contact_force(m, d, ix) * float(axis_world[:2] @ self._hole_out(d))
        f_norm = float(np.linalg.norm(d.sensordata[ix.sensor_contact + 1 : ix.sensor_contact + 4]))
        T["contact_norm"][k] = f_norm
        self._over = self._over + 1 if f_norm > sc.force_limit_n else 0
        T["F_virtual"][k] = F_virtual
        T["F_friction_target"][k] = fr.target_n if fr.engaged else 0.0  # what the hole resists with now
        T["plug_depth"][k] = fr.depth_m
        T["engaged"][k] = fr.engaged
        T["plug_speed"][k] = X_dot @ n
        T["tau"][k] = tau
        T["tau_cmd"][k] = tau_cmd
        if "W_norm" in st:
            T["W_norm"][k] = st["W_norm"]
        if "V" in st:
            T["V"][k] = st["V"]
        T["momentum"][k] = self._momentum() - self.P0
        T["q"][k] = q
        T["qd"][k] = qd
        self.qpos_log[k] = d.qpos
        self.traj.length = k + 1
        self.k += 1
        if k + 1 < self.n_steps:
            mujoco.mj_step(m, d, sc.substeps)
            # After an RK4 step, data holds stage quantities; forward once so that sensors, qacc and
            # momentum describe the new state (sampled with the torque just applied).
            mujoco.mj_forward(m, d)
            self._check(k, t)
        return k

    def _grasp(self, t: float) -> None:
        m, d, ix = self.model, self.data, self.ix
        for eq, adr in zip(ix.eq_grasp, ix.qpos_release):
            m.eq_data[eq, 0] = d.qpos[adr]  # joint1 = polycoef[0]: lock where it is
            d.eq_active[eq] = 1
        self._grasped = True
        self.event(t, "INFO", "grasp closed")

    def _check(self, k: int, t: float) -> None:
        d = self.data
        if not math.isfinite(float(d.qvel.sum() + d.qpos.sum())):
            raise PhysicsError(f"simulation diverged (NaN/inf state) at step {k}, t = {t:.3f} s")
        counts = d.warning.number
        if counts.any():
            name = mujoco.mjtWarning(int(np.flatnonzero(counts)[0])).name
            raise PhysicsError(f"MuJoCo warning {name} at step {k}, t = {t:.3f} s")
        if self._over * self.scenario.control_dt_s > JAM_S:
            raise PhysicsError(
                f"jam: contact force above the force limit {self.scenario.force_limit_n} N for more than "
                f"{JAM_S} s at step {k}, t = {t:.3f} s"
            )
        if self._saturated * self.scenario.control_dt_s > 1.0:
            raise PhysicsError(f"torques saturated for more than 1 s at step {k}, t = {t:.3f} s")


def run(scenario: Scenario, controller: str | None = None, seed: int | None = None, sinks=()) -> RunResult:
    """Run a scenario to the end (or to a failure) and return its trajectory."""
    t_wall = time.perf_counter()
    sim = Simulation(scenario, controller, seed)
    status, message = "ok", ""
    for s in sinks:
        s.start(sim)
    try:
        while not sim.done:
            k = sim.step()
            for s in sinks:
                s.step(sim, k)
    except PhysicsError as exc:
        status, message = "diverged", str(exc)
        sim.event(sim.k * scenario.control_dt_s, "ERROR", message)
    except (KeyboardInterrupt, SystemExit):  # SystemExit: SIGTERM as raised by the signal guard
        status, message = "interrupted", f"interrupted at t = {sim.k * scenario.control_dt_s:.3f} s"
        sim.event(sim.k * scenario.control_dt_s, "WARNING", message)
    finally:
        for s in sinks:
            s.close(sim, status)
    return RunResult(
        scenario=scenario,
        controller=sim.controller_name,
        seed=sim.seed,
        traj=sim.traj,
        status=status,
        message=message,
        wall_time_s=time.perf_counter() - t_wall,
        events=sim.events,
        belief=sim.belief,
        truth=sim.truth,
        qpos=sim.qpos_log[: sim.traj.length],
    )
