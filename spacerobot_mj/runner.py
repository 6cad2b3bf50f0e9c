"""The run loop: scenario -> ground truth + controller -> a recorded trajectory (STYLE.md rule 3).

observe (sensors a real robot has) -> reference -> controller -> actuators -> friction fixture ->
raw ground truth into preallocated rows -> ``mj_step`` (split so that its first forward pass is
not done twice). The recorded channels are derived from the raw rows in blocks, vectorised
(:meth:`Simulation.flush`); sinks (MCAP, video) are fed with those blocks and compute nothing.
Divergence raises :class:`PhysicsError` with the step and time.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from .controllers import make_controller
from .controllers.base import Observation, wrist_force_along_rows
from .model import TABLE1, plug_pose
from .model._jit import njit
from .model.kinematics import chain_lengths, plug_motion_rows
from .model.params import RobotParams
from .reference import ReferenceGenerator
from .scenario import Scenario
from .sim import load_model, truth_params
from .sim.friction import FULL_ENGAGEMENT_DEPTH_M, FrictionFixture, FrictionProfile, axial_contact_forces

__all__ = ["BLOCK_STEPS", "PhysicsError", "Trajectory", "RunResult", "Simulation", "run"]


class PhysicsError(RuntimeError):
    """The simulation diverged (NaN/inf, MuJoCo warning, persistent saturation)."""


CLAMP_WARN_S = 0.05  # an engaged clamp below its target for longer than this is reported [s]
BLOCK_STEPS = 250  # rows derived and handed to the sinks at a time (0.25 s at 1 kHz), and the raw ring size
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


def _as_index(idx) -> slice | np.ndarray:
    """A contiguous index array as a slice (views, cheaper per step), else the array."""
    a = np.asarray(idx, dtype=int)
    if a.size and np.array_equal(a, np.arange(a[0], a[0] + a.size)):
        return slice(int(a[0]), int(a[0]) + a.size)
    return a


@njit
def _clip_kernel(tau_cmd: np.ndarray, lo: np.ndarray, hi: np.ndarray, tau: np.ndarray) -> bool:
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


class Simulation:
    """One scenario on the ground truth with one controller. ``step()`` advances a control step.

    Per step the loop does only what must happen in time: sense, control, actuate, the friction
    fixture, the divergence checks, and a copy of the raw ground truth (MuJoCo's qpos, qvel,
    qacc, sensordata, the mouth frame, the carrier's momentum) into preallocated rows. The
    recorded channels (:data:`CHANNELS`) are derived from those rows, vectorised, by
    :meth:`flush`; :attr:`traj` is always complete up to the last step taken.
    """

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
        # Per stage, for deriving recorded rows: the true chain lengths of eq. 4 and the task axis n.
        self._stage_lengths = np.array([chain_lengths(self._truth_sets[s.holding, s.tracked]) for s in scenario.stages])
        self._stage_axes = np.array([s.axis for s in scenario.stages], dtype=float)
        self.ctrl_lo = m.actuator_ctrlrange[ix.act_robot, 0].copy()
        self.ctrl_hi = m.actuator_ctrlrange[ix.act_robot, 1].copy()
        self.n_steps = round(scenario.duration_s / scenario.control_dt_s) + 1
        self.events: list[tuple[float, str, str]] = []
        self._q_ix, self._dof_ix = _as_index(ix.qpos_theta), _as_index(ix.dof_theta)
        self._act_ix = _as_index(ix.act_robot)
        n = self.n_steps
        self._traj = Trajectory(n)
        self.qpos_log = np.full((n, m.nq), np.nan)  # full ground-truth state, for re-rendering
        # Raw ground truth as MuJoCo holds it before integrating a step: a ring of BLOCK_STEPS rows
        # (step k in row k % BLOCK_STEPS), derived into the trajectory by flush() before it wraps.
        B = BLOCK_STEPS
        self._qvel = np.full((B, m.nv), np.nan)
        self._qacc = np.full((B, m.nv), np.nan)
        self._sens = np.full((B, m.nsensordata), np.nan)
        self._mouth = np.full((B, 9), np.nan)  # hole mouth frame (world rotation, row-major)
        self._sublin = np.full((B, 3), np.nan)  # carrier subtree linear velocity [m/s]
        self._tau_cmd = np.full((B, 4), np.nan)
        self._X_c = np.full((B, 4), np.nan)
        self._V = np.full(B, np.nan)
        self._fix = np.full((B, 3), np.nan)  # friction target [N], tip depth [m], engaged [-]
        self._net = getattr(self.controller, "network", None)
        self._has_V = "V" in self.controller.state()  # V stays NaN for a controller without one
        self._W = np.full((B, *self._net.W_hat.shape), np.nan) if self._net is not None else None
        self._tau = np.zeros(4)
        self.k = 0
        self._rows = 0  # raw rows recorded
        self._flushed = 0  # rows whose channels are derived
        self.emitted = 0  # rows handed to the sinks (run())
        self._grasped = False
        self._full_step = False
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
        # The hole is fixed on the carrier: its outward axis in the carrier frame is a constant.
        R0 = d.xmat[ix.body_carrier].reshape(3, 3)
        self._hole_out_carrier = (R0.T @ d.site_xmat[ix.site_mouth].reshape(3, 3)[:, 1])[:2]
        s0 = self.scenario.stages[0]
        X0 = plug_pose(self._truth_sets[(s0.holding, s0.tracked)], d.qpos[ix.qpos_theta])
        self.reference = ReferenceGenerator(self.scenario, X0)
        self.ref_table = self.reference.table(np.arange(self.n_steps) * self.scenario.control_dt_s)
        self._stage_of = self.ref_table.stage.tolist()
        self._F_yd = self.ref_table.F_yd.tolist()
        self._refs = [self.reference.stage_reference(i) for i in range(len(self.scenario.stages))]
        self._obs = Observation(t=0.0, q_theta=np.zeros(4), q_theta_dot=np.zeros(4), wrist_force=np.zeros(2))
        self._stage = -1
        # Views of data's arrays (MjData buffers never move), read or written every step.
        self._v_qpos, self._v_qvel, self._v_qacc, self._v_sens = d.qpos, d.qvel, d.qacc, d.sensordata
        self._v_mouth = d.site_xmat[ix.site_mouth]
        self._v_sublin = d.subtree_linvel[ix.body_carrier]
        self._v_ctrl = d.ctrl[self._act_ix]
        if not np.shares_memory(self._v_ctrl, d.ctrl):
            raise ValueError("the robot's actuators must be contiguous in the model (ctrl is written through a view)")
        self._v_warning = d.warning

    def _momentum(self) -> np.ndarray:
        ix = self.ix
        return self.model.body_subtreemass[ix.body_carrier] * self.data.subtree_linvel[ix.body_carrier, :2]

    def event(self, t: float, level: str, text: str) -> None:
        self.events.append((t, level, text))

    # -- loop --------------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.k >= self.n_steps

    @property
    def traj(self) -> Trajectory:
        """The recorded channels, derived up to the last step taken."""
        self.flush()
        return self._traj

    def step(self) -> int:
        """One control step; returns the index of the recorded row."""
        d, ix, sc = self.data, self.ix, self.scenario
        k = self.k
        t = k * sc.control_dt_s
        i = self._stage_of[k]
        if i != self._stage:
            self._stage = i
            stage = sc.stages[i]
            self.event(t, "INFO", f"stage {i} '{stage.name}' starts")
            if stage.grasp and not self._grasped:
                self._grasp(t)
        ref = self._refs[i]
        R = self.ref_table
        ref.X_d, ref.X_d_dot, ref.X_d_ddot, ref.F_yd = R.X_d[k], R.X_d_dot[k], R.X_d_ddot[k], self._F_yd[k]
        obs = self._obs
        obs.t = t
        obs.q_theta = self._v_qpos[self._q_ix].copy()
        obs.q_theta_dot = self._v_qvel[self._dof_ix].copy()
        sd = self._v_sens
        a = ix.sensor_wrist_force
        fw = sd[a : a + 2].copy()
        obs.wrist_force = fw + self.rng.normal(0.0, sc.wrist_noise_n, 2) if sc.wrist_noise_n > 0 else fw
        obs.wrist_torque = float(sd[ix.sensor_wrist_torque + 2])
        ctrl = self.controller
        tau_cmd = ctrl.compute(obs, ref)
        if _clip_kernel(tau_cmd, self.ctrl_lo, self.ctrl_hi, self._v_ctrl):
            if not math.isfinite(float(tau_cmd.sum())):
                raise PhysicsError(f"controller returned non-finite torque at step {k}, t = {t:.3f} s")
            self._saturated += 1
        else:
            self._saturated = 0
        fr = self.fixture.update(d, t)
        if fr.events:
            for e in fr.events:
                self.event(t, "INFO", e)
        # Below target while fully engaged (the nose ramp-in at entry and exit is expected).
        if not fr.clamp_saturated and fr.depth_m >= FULL_ENGAGEMENT_DEPTH_M:
            self._unsat += 1
            if self._unsat * sc.control_dt_s > CLAMP_WARN_S and not self._clamp_warned:
                self._clamp_warned = True
                self.event(t, "WARNING", "hole clamp not saturated: friction below its target (docs/contact.md)")
        else:
            self._unsat = 0
        c = ix.sensor_contact
        f2 = float(sd[c + 1]) ** 2 + float(sd[c + 2]) ** 2 + float(sd[c + 3]) ** 2
        self._over = self._over + 1 if f2 > sc.force_limit_n**2 else 0

        # Raw ground truth at this step (before integrating it); channels are derived in flush().
        if k - self._flushed >= BLOCK_STEPS:
            self.flush()
        r = k % BLOCK_STEPS
        self.qpos_log[k] = self._v_qpos
        self._qvel[r] = self._v_qvel
        self._qacc[r] = self._v_qacc
        self._sens[r] = sd
        self._mouth[r] = self._v_mouth
        self._sublin[r] = self._v_sublin
        self._tau_cmd[r] = tau_cmd
        self._X_c[r] = ctrl.X_c
        if self._has_V:
            self._V[r] = ctrl.V
        if self._W is not None and self._net is not None:
            self._W[r] = self._net.W_hat
        self._fix[r] = (fr.target_n if fr.engaged else 0.0, fr.depth_m, fr.engaged)
        self._rows = k + 1
        self.k += 1
        if k + 1 < self.n_steps:
            self._integrate(sc.substeps)
            self._check(k, t)
        return k

    def _integrate(self, substeps: int) -> None:
        """``mj_step(m, d, substeps)`` without its first ``mj_forward``, which the loop already did.

        data holds the full forward pass of this state (with the previous torque: what the sensors
        read); only the acceleration stage depends on the torque just written, so it is redone
        (``mj_forwardSkip`` past the velocity stage) before MuJoCo's own RK4. A step that changed the
        model's constraints (the grasp: equalities are built in the position stage) takes a full
        ``mj_step`` instead. Bit-identical to ``mj_step`` (tests/test_reliability.py). MuJoCo's bad-value
        checks run as in mj_step: acceleration after the forward pass, position and velocity on the new
        state (mj_step checks those before its next step). After the step, a full ``mj_forward`` makes
        sensors, qacc and momentum describe the new state.
        """
        m, d = self.model, self.data
        if self._full_step:
            self._full_step = False
            mujoco.mj_step(m, d, substeps)
            mujoco.mj_forward(m, d)
            return
        mujoco.mj_forwardSkip(m, d, mujoco.mjtStage.mjSTAGE_VEL, 1)
        mujoco.mj_checkAcc(m, d)
        mujoco.mj_RungeKutta(m, d, 4)
        if substeps > 1:
            mujoco.mj_step(m, d, substeps - 1)
        mujoco.mj_checkPos(m, d)
        mujoco.mj_checkVel(m, d)
        mujoco.mj_forward(m, d)

    def flush(self) -> tuple[int, int]:
        """Derive the recorded channels of the rows not yet derived; returns that row range."""
        k0, k1 = self._flushed, self._rows
        if k1 <= k0:
            return k0, k0
        ix, T, R = self.ix, self._traj.data, self.ref_table
        rows = slice(k0, k1)
        ring = np.arange(k0, k1) % BLOCK_STEPS
        n = k1 - k0
        q = np.ascontiguousarray(self.qpos_log[rows][:, self._q_ix])
        qd = np.ascontiguousarray(self._qvel[ring][:, self._dof_ix])
        qdd = np.ascontiguousarray(self._qacc[ring][:, self._dof_ix])
        stage = R.stage[rows]
        lengths, axes = self._stage_lengths[stage], self._stage_axes[stage]
        X, X_dot, X_ddot = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
        plug_motion_rows(lengths, q, qd, qdd, X, X_dot, X_ddot)
        sens = self._sens[ring]
        a = ix.sensor_wrist_force
        F_meas = np.empty(n)
        wrist_force_along_rows(np.ascontiguousarray(sens[:, a : a + 2]), X[:, 3].copy(), axes, F_meas)
        adm = self.controller.admittance
        dot = lambda u, v: np.einsum("ij,ij->i", u, v)  # noqa: E731
        c = ix.sensor_contact
        out = {
            "t": R.t[rows],
            "stage": stage,
            "X": X,
            "X_dot": X_dot,
            "X_d": R.X_d[rows],
            "X_d_dot": R.X_d_dot[rows],
            "X_c": self._X_c[ring],
            "F_yd": R.F_yd[rows],
            # The true wrist force (no sensor noise) in the carrier frame, along n.
            "F_meas": F_meas,
            # Contact force on the plug along n (the hole's outward axis is -n for insertion).
            "F_contact": axial_contact_forces(sens, self._mouth[ring], ix) * (axes[:, 1:3] @ self._hole_out_carrier),
            "contact_norm": np.linalg.norm(sens[:, c + 1 : c + 4], axis=1),
            "F_virtual": dot(
                axes,
                adm.M_Bt * (X_ddot - R.X_d_ddot[rows])
                + adm.B_Bt * (X_dot - R.X_d_dot[rows])
                + adm.K_Bt * (X - R.X_d[rows]),
            ),  # fmt: skip
            "F_friction_target": self._fix[ring, 0],
            "plug_depth": self._fix[ring, 1],
            "engaged": self._fix[ring, 2],
            "plug_speed": dot(X_dot, axes),
            "tau": np.clip(self._tau_cmd[ring], self.ctrl_lo, self.ctrl_hi),
            "tau_cmd": self._tau_cmd[ring],
            "V": self._V[ring],
            "momentum": self.model.body_subtreemass[ix.body_carrier] * self._sublin[ring, :2] - self.P0,
            "q": q,
            "qd": qd,
        }
        if self._W is not None:
            out["W_norm"] = np.linalg.norm(self._W[ring], axis=2)
        for key, v in out.items():
            T[key][rows] = v
        self._traj.length = k1
        self._flushed = k1
        return k0, k1

    def _grasp(self, t: float) -> None:
        m, d, ix = self.model, self.data, self.ix
        for eq, adr in zip(ix.eq_grasp, ix.qpos_release):
            m.eq_data[eq, 0] = d.qpos[adr]  # joint1 = polycoef[0]: lock where it is
            d.eq_active[eq] = 1
        self._grasped = True
        self._full_step = True  # the constraints changed: this step's forward pass is redone whole
        self.event(t, "INFO", "grasp closed")

    def _check(self, k: int, t: float) -> None:
        counts = self._v_warning.number
        if counts.any():
            name = mujoco.mjtWarning(int(np.flatnonzero(counts)[0])).name
            bad_state = name in ("mjWARN_BADQPOS", "mjWARN_BADQVEL", "mjWARN_BADQACC")
            detail = " (NaN/inf or huge state)" if bad_state else ""
            raise PhysicsError(f"simulation diverged: MuJoCo warning {name}{detail} at step {k}, t = {t:.3f} s")
        if self._over * self.scenario.control_dt_s > JAM_S:
            raise PhysicsError(
                f"jam: contact force above the force limit {self.scenario.force_limit_n} N for more than "
                f"{JAM_S} s at step {k}, t = {t:.3f} s"
            )
        if self._saturated * self.scenario.control_dt_s > 1.0:
            raise PhysicsError(f"torques saturated for more than 1 s at step {k}, t = {t:.3f} s")


def _emit(sim: Simulation, sinks) -> None:
    """Hand the rows derived since the last hand-over to every sink, as one step that a signal cannot cut
    (a Ctrl-C is raised once the block is handed over; reading ``sim.traj`` meanwhile loses nothing)."""
    from .logging.interrupts import GUARD  # here: a run without sinks does not load the logging stack

    sim.flush()
    k0, k1 = sim.emitted, sim.traj.length
    if k1 > k0:
        with GUARD.critical():
            for s in sinks:
                s.block(sim, k0, k1)
            sim.emitted = k1


def run(scenario: Scenario, controller: str | None = None, seed: int | None = None, sinks=()) -> RunResult:
    """Run a scenario to the end (or to a failure) and return its trajectory.

    Sinks (:class:`~spacerobot_mj.logging.RunSink`) get ``start(sim)``; ``step(sim, k)`` after every
    step if their ``live`` attribute is true (they need the live MuJoCo state, e.g. video);
    ``block(sim, k0, k1)`` with the derived rows [k0, k1) of ``sim.traj`` every :data:`BLOCK_STEPS`
    steps and at the end, however the run ends; then ``close(sim, status)``.
    """
    t_wall = time.perf_counter()
    sim = Simulation(scenario, controller, seed)
    status, message = "ok", ""
    for s in sinks:
        s.start(sim)
    live = [s for s in sinks if getattr(s, "live", False)]
    try:
        try:
            while not sim.done:
                k = sim.step()
                for s in live:
                    s.step(sim, k)
                if sim.k % BLOCK_STEPS == 0:
                    _emit(sim, sinks)
        except PhysicsError as exc:
            status, message = "diverged", str(exc)
            sim.event(sim.k * scenario.control_dt_s, "ERROR", message)
        except (KeyboardInterrupt, SystemExit):  # SystemExit: SIGTERM as raised by the signal guard
            status, message = "interrupted", f"interrupted at t = {sim.k * scenario.control_dt_s:.3f} s"
            sim.event(sim.k * scenario.control_dt_s, "WARNING", message)
        finally:
            _emit(sim, sinks)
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
