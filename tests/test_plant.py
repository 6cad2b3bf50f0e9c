"""The plant's split step against MuJoCo's own mj_step (every integrator, with contact, the grasp), and the
ground truth the recorder reads from MuJoCo against the analytic model (belief = truth)."""

import copy

import mujoco
import numpy as np
import pytest

from spacerobot_mj.core.loop import run
from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.model import plug_kinematics
from spacerobot_mj.model.kinematics import chain_lengths, plug_motion_rows
from spacerobot_mj.sim.plant import integrator_stage, split_step

#: [rad, m]: site frames vs the analytic chain of Liu & Chen 2023, eq. 4: round-off of metre-scale sums
POSE_TOL = 1e-13
#: [m/s, rad/s]: frame velocity sensors vs J_Bt q_dot (eq. 5)
RATE_TOL = 1e-12
#: [m/s², rad/s²]: frame acceleration sensors vs J_Bt q_ddot + J_dot q_dot (eq. 8), qacc from MuJoCo
ACC_TOL = 1e-9
FIELDS = ("qpos", "qvel", "qacc", "sensordata", "time")


class _At:
    """A live sink that calls ``fn(plant, k)`` after step ``k``."""

    live = True

    def __init__(self, fn):
        self.fn = fn

    def start(self, info):
        pass

    def step(self, plant, k):
        self.fn(plant, k)

    def block(self, traj, k0, k1):
        pass

    def close(self, traj, status):
        pass


def _compare_split(model, data, rng, n, act):
    """n steps: a torque written after the forward pass, then split_step on data vs mj_step on a copy."""
    stage = integrator_stage(model)
    for _ in range(n):
        ref = copy.copy(data)
        ref.ctrl[act] += rng.normal(0.0, 0.5, len(act))
        data.ctrl[:] = ref.ctrl
        mujoco.mj_step(model, ref)
        mujoco.mj_forward(model, ref)
        split_step(model, data, 1, stage)
        for name in FIELDS:
            assert np.array_equal(getattr(data, name), getattr(ref, name)), name


@pytest.mark.slow
@pytest.mark.parametrize("integrator", ["RK4", "EULER", "IMPLICIT", "IMPLICITFAST"])
def test_split_step_is_bit_identical_to_mj_step_for_every_integrator(integrator):
    """With the plug between the pads (contacts, the clamp servo, the solver's warm start)."""
    checked = []

    def check(plant, k):
        if k == 12_000:
            m = plant.model
            m.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
            d = copy.copy(plant.data)
            mujoco.mj_forward(m, d)
            assert d.ncon > 0
            _compare_split(m, d, np.random.default_rng(0), 30, plant.ix.act_robot)
            m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
            checked.append(k)

    sc = load_scenario("insertion_constant_friction")
    assert run(sc, sinks=[_At(check)]).status == "ok"
    assert checked == [12_000]


CHECK_EVERY = 10  # steps between two checks away from events
CHECK_AFTER_EVENT = 5  # steps checked from each event on


@pytest.mark.slow
def test_split_step_matches_mj_step_through_a_whole_extraction():
    """Steps of 5.3, against mj_step on a copy: every step from an event or a switch of the hole lock on (the
    grasp's equalities change the constraints; the lock's switches rebuild them) to CHECK_AFTER_EVENT steps
    later, and one step in CHECK_EVERY otherwise (each check copies MjData: all 16 000 steps took 12 s)."""
    from spacerobot_mj.sim.plant import Plant

    worst, checked_steps, since_event, step = [0.0], [0], [CHECK_AFTER_EVENT], [0]
    n_events: list[tuple[int, bool]] = [(0, False)]
    integrate = Plant._integrate

    def checked(self, substeps):
        # an event this step (grasp, breakaway, plug out), or the hole lock switched (no event of its own)
        mark = (len(self.events), getattr(self.fixture, "locked", False))
        if mark != n_events[0]:
            n_events[0], since_event[0] = mark, 0
        since_event[0] += 1
        step[0] += 1
        if since_event[0] > CHECK_AFTER_EVENT and step[0] % CHECK_EVERY:
            integrate(self, substeps)
            return
        checked_steps[0] += 1
        ref = copy.copy(self.data)
        mujoco.mj_step(self.model, ref, substeps)
        mujoco.mj_forward(self.model, ref)
        integrate(self, substeps)
        for name in ("qpos", "qvel", "qacc", "sensordata"):
            worst[0] = max(worst[0], float(np.abs(getattr(self.data, name) - getattr(ref, name)).max()))

    Plant._integrate = checked
    try:
        r = run(load_scenario("extraction"))
    finally:
        Plant._integrate = integrate
    assert r.status == "ok" and any("grasp closed" in e[2] for e in r.events)
    assert checked_steps[0] >= len(r.events) * CHECK_AFTER_EVENT
    assert worst[0] == 0.0


def test_an_unsupported_integrator_is_refused():
    class Fake:
        class opt:
            integrator = 99

    with pytest.raises(ValueError):
        integrator_stage(Fake)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["insertion_constant_friction", "extraction"])
def test_recorded_ground_truth_equals_the_analytic_model_with_the_true_parameters(name):
    """X, X_dot, X_ddot recorded from MuJoCo's sites and frame sensors agree with Liu & Chen 2023, eq. 4, 5, 8
    evaluated with the MJCF's own parameters on MuJoCo's q, q_dot, q_ddot, on every step of a whole run."""
    qacc = []

    def grab(plant, k):  # the state after step k is step k + 1's: keep its theta accelerations
        qacc.append(plant.data.qacc[plant.ix.dof_theta].copy())

    sc = load_scenario(name)
    r = run(sc, sinks=[_At(grab)])
    T = r.trajectory
    truth = r.truth
    stage = T["stage"].astype(int)
    L = np.array([chain_lengths(truth.for_task(s.holding, s.tracked)) for s in sc.stages])  # per stage
    q, qd = np.ascontiguousarray(T["true.q_theta"]), np.ascontiguousarray(T["true.q_theta_dot"])
    qdd = np.ascontiguousarray(np.vstack([np.zeros((1, 4)), np.array(qacc)])[: len(q)])
    X, X_dot, X_ddot = np.empty_like(q), np.empty_like(q), np.empty_like(q)
    plug_motion_rows(np.ascontiguousarray(L[stage]), q, qd, qdd, X, X_dot, X_ddot)
    assert np.abs(T["X"] - X).max() <= POSE_TOL
    assert np.abs(T["X_dot"] - X_dot).max() <= RATE_TOL
    assert np.abs(T["X_ddot"][1:] - X_ddot[1:]).max() <= ACC_TOL  # row 0: qacc of the initial forward pass
    X0 = plug_kinematics(truth.for_task(sc.stages[0].holding, sc.stages[0].tracked), q[0], qd[0])[0]
    assert np.abs(T["X"][0] - X0).max() <= POSE_TOL
