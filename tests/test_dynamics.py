"""The analytic model (Liu & Chen 2023, eq. 1-5, 9) against MuJoCo and against physics."""

import mujoco
import numpy as np
import pytest

from spacerobot_mj.model import (
    base_velocity,
    bias,
    coriolis_matrix,
    mass_matrix,
    plug_jacobian,
    plug_jacobian_dot,
    plug_pose,
    reduced_dynamics,
)
from spacerobot_mj.sim import load_model, truth_params

M_REL_TOL = 1e-9  # two exact algorithms (CRB vs closed form) agree to round-off
BIAS_REL_TOL = 1e-9  # RNE vs closed-form centripetal terms, same
ACC_REL_TOL = 1e-8  # adds a 6x6 solve and a Schur complement
POS_TOL = 1e-12  # [m] forward kinematics, two implementations
FD_REL_TOL = 1e-6  # central differences with h = 1e-6 have O(h^2) + round-off/h error ~1e-9 relative
SKEW_TOL = 1e-7  # relative; Mdot by central differences (h = 1e-6)
MOMENTUM_TOL = 1e-9  # [kg m/s] after 10 s; RK4 at dt = 1 ms keeps ~1e-12 at these rates (docs/model.md)
N_CONFIGS = 100


@pytest.fixture(scope="module")
def rigid():
    model, ix = load_model(rigid_pads=True)
    return model, ix, mujoco.MjData(model), truth_params(model)


def _configs(n, seed=0):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        yield rng.uniform(-np.pi, np.pi, 4), rng.uniform(-1.5, 1.5, 4), rng.uniform(-0.5, 0.5, 2), rng


def _set(model, ix, data, qt, qdt, vb):
    data.qpos[:] = model.qpos0
    data.qvel[:] = 0
    data.qpos[ix.qpos_theta] = qt
    data.qvel[ix.dof_theta] = qdt
    data.qvel[ix.dof_base] = vb
    mujoco.mj_forward(model, data)


def test_mass_matrix_matches_mujoco(rigid):
    model, ix, data, params = rigid
    worst = 0.0
    for qt, qdt, vb, _ in _configs(N_CONFIGS):
        _set(model, ix, data, qt, qdt, vb)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        worst = max(worst, np.abs(M - mass_matrix(params, qt)).max() / np.abs(M).max())
    assert worst <= M_REL_TOL


def test_bias_matches_mujoco(rigid):
    model, ix, data, params = rigid
    for qt, qdt, vb, _ in _configs(N_CONFIGS, seed=1):
        _set(model, ix, data, qt, qdt, vb)
        c = bias(params, qt, qdt)
        assert np.abs(data.qfrc_bias - c).max() <= BIAS_REL_TOL * max(1.0, np.abs(c).max())
        qd = np.concatenate([vb, qdt])
        for form in ("christoffel", "multibody"):
            H = coriolis_matrix(params, qt, qd, form)
            np.testing.assert_allclose(H @ qd, c, atol=BIAS_REL_TOL * max(1.0, np.abs(c).max()))


def test_reduced_dynamics_match_free_floating_mujoco(rigid):
    """MuJoCo's theta accelerations with a free base vs M_theta^-1 (tau - c_theta) (eq. 3)."""
    model, ix, data, params = rigid
    worst = {"exact": 0.0, "paper": 0.0, "paper-multibody": 0.0}
    for qt, qdt, _, rng in _configs(N_CONFIGS, seed=2):
        vb = base_velocity(params, qt, qdt)  # zero total momentum, as the paper assumes
        _set(model, ix, data, qt, qdt, vb)
        tau = rng.uniform(-5, 5, 4)
        data.ctrl[ix.act_robot] = tau
        mujoco.mj_forward(model, data)
        acc = data.qacc[ix.dof_theta]
        for form in worst:
            r = reduced_dynamics(params, qt, qdt, form)
            a = np.linalg.solve(r.M_theta, tau - r.c_theta)
            worst[form] = max(worst[form], np.abs(a - acc).max() / np.abs(acc).max())
    # All three agree with MuJoCo: for this robot H11 = H21 = 0 for either factorisation (M11 is
    # constant and M12 is the gradient of the mass-weighted CoM), so the paper's literal H_theta
    # drops nothing (docs/model.md, "eq. 3"). Measured: ~1e-14.
    assert max(worst.values()) <= ACC_REL_TOL


def test_plug_pose_matches_sites(rigid):
    model, ix, data, params = rigid
    for qt, qdt, vb, _ in _configs(N_CONFIGS, seed=3):
        _set(model, ix, data, qt, qdt, vb)
        X = plug_pose(params, qt)
        # Relative to O1 in the carrier frame: the framepos sensor with reftype o1.
        tip = data.sensordata[ix.sensor_tip_in_carrier : ix.sensor_tip_in_carrier + 2]
        assert np.abs(X[1:3] - tip).max() <= POS_TOL
        # theta_Bt from the plug body's world rotation (hinges about -z: clockwise angle).
        R = data.xmat[ix.body_plug].reshape(3, 3)
        ang = np.arctan2(R[0, 1], R[0, 0])  # clockwise angle of the body frame
        assert abs(np.angle(np.exp(1j * (X[3] + X[0] - ang)))) <= POS_TOL


def test_initial_pose_is_the_papers():
    model, ix = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    X = plug_pose(truth_params(model), data.qpos[ix.qpos_theta])
    np.testing.assert_allclose(X[1:3], [1.700, 0.5196], atol=1e-4)  # paper rounds to 0.1 mm
    assert X[3] == pytest.approx(5 * np.pi / 6)


def test_jacobian_and_derivative_by_finite_differences(rigid):
    *_, params = rigid
    h = 1e-6
    for qt, qdt, _, _ in _configs(20, seed=4):
        J = plug_jacobian(params, qt)
        Jfd = np.column_stack(
            [(plug_pose(params, qt + h * e) - plug_pose(params, qt - h * e)) / (2 * h) for e in np.eye(4)]
        )
        assert np.abs(J - Jfd).max() <= FD_REL_TOL
        Jd = plug_jacobian_dot(params, qt, qdt)
        Jdfd = (plug_jacobian(params, qt + h * qdt) - plug_jacobian(params, qt - h * qdt)) / (2 * h)
        assert np.abs(Jd - Jdfd).max() <= FD_REL_TOL * max(1.0, np.abs(Jd).max())


def _task_skew(params, qt, qd, form):
    """Relative asymmetry of Mdot_X - 2 H_X (Property 1 of Liu & Chen 2023)."""
    h = 1e-6

    def MX(q):
        Ji = np.linalg.inv(plug_jacobian(params, q))
        return Ji.T @ reduced_dynamics(params, q, np.zeros(4)).M_theta @ Ji

    M = mass_matrix(params, qt)
    K = M[2:, :2] @ np.linalg.inv(M[:2, :2])
    H = coriolis_matrix(params, qt, np.concatenate([base_velocity(params, qt, qd), qd]), form)
    H_theta = H[2:, 2:] - K @ H[:2, 2:]
    Ji = np.linalg.inv(plug_jacobian(params, qt))
    M_theta = reduced_dynamics(params, qt, qd).M_theta
    H_X = Ji.T @ (H_theta - M_theta @ Ji @ plug_jacobian_dot(params, qt, qd)) @ Ji
    MXd = (MX(qt + h * qd) - MX(qt - h * qd)) / (2 * h)
    # The library's eq. 9 (analytic M_X_dot from a finite-difference M_theta_dot) agrees with this.
    from spacerobot_mj.model import task_space_coriolis

    Mtd = (reduced_dynamics(params, qt + h * qd, qd).M_theta - reduced_dynamics(params, qt - h * qd, qd).M_theta) / (
        2 * h
    )
    MXd_lib, H_X_lib = task_space_coriolis(
        Mtd, H_theta, M_theta, plug_jacobian(params, qt), plug_jacobian_dot(params, qt, qd)
    )
    np.testing.assert_allclose(H_X_lib, H_X, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(MXd_lib, MXd, rtol=1e-5, atol=1e-7)
    A = MXd - 2 * H_X
    return np.abs(A + A.T).max() / np.abs(MXd).max()


def test_property1_skew_symmetry(rigid):
    """Mdot - 2H is skew for both factorisations, and so is Mdot_X - 2 H_X of the reduced task-space
    model (eq. 9) built from the paper's H_theta (Property 1 of Liu & Chen 2023)."""
    *_, params = rigid
    rng = np.random.default_rng(5)
    worst = {"christoffel": 0.0, "multibody": 0.0}
    task = {"christoffel": 0.0, "multibody": 0.0}
    for _ in range(20):
        qt = rng.uniform(-1, 1, 4) + np.array([0, 0.5, 1.5, 1.0])  # away from singular J_Bt
        qd = rng.uniform(-1, 1, 4)
        h = 1e-6
        Md = (mass_matrix(params, qt + h * qd) - mass_matrix(params, qt - h * qd)) / (2 * h)
        qd_full = np.concatenate([base_velocity(params, qt, qd), qd])
        for form in worst:
            A = Md - 2 * coriolis_matrix(params, qt, qd_full, form)
            worst[form] = max(worst[form], np.abs(A + A.T).max() / np.abs(Md).max())
            task[form] = max(task[form], _task_skew(params, qt, qd, form))
    assert worst["christoffel"] <= SKEW_TOL and worst["multibody"] <= SKEW_TOL
    assert max(task.values()) <= SKEW_TOL


def test_linear_momentum_conserved_under_random_torques():
    """Free-floating: zero momentum stays zero for 10 s of random torques (pads free, RK4)."""
    model, ix = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(6)
    mass = model.body_subtreemass[ix.body_carrier]
    steps_per_change = round(0.05 / model.opt.timestep)
    worst = max_rate = 0.0
    for _ in range(round(10.0 / 0.05)):
        data.ctrl[ix.act_robot] = rng.uniform(-0.3, 0.3, 4)
        for _ in range(steps_per_change):
            mujoco.mj_step(model, data)
            worst = max(worst, float(np.linalg.norm(mass * data.subtree_linvel[ix.body_carrier, :2])))
        max_rate = max(max_rate, np.abs(data.qvel[ix.dof_theta]).max())
    assert 0.5 < max_rate < 2.0  # the paper's regime: joint rates around 1 rad/s
    assert worst <= MOMENTUM_TOL


@pytest.mark.slow
def test_fast_evaluators_match_the_reference_ones():
    """ReducedModel (composite-body, compiled) and TaskModel vs the reference implementations; closed-form J^-1."""
    from spacerobot_mj.model import TABLE1, ReducedModel, TaskModel, plug_jacobian_inverse, plug_kinematics

    rng = np.random.default_rng(7)
    for params in (TABLE1.perturbed(0.9, 1.2, 0.02), TABLE1.without_payload()):
        rm = ReducedModel(params)
        for _ in range(50):
            q, qd = rng.uniform(-np.pi, np.pi, 4), rng.uniform(-1.5, 1.5, 4)
            ref = reduced_dynamics(params, q, qd)
            M, c = rm(q, qd)
            assert np.abs(M - ref.M_theta).max() <= M_REL_TOL * np.abs(ref.M_theta).max()
            assert np.abs(c - ref.c_theta).max() <= BIAS_REL_TOL * max(1.0, np.abs(ref.c_theta).max())
            # plug_kinematics itself is checked against sites and finite differences above.
            X, J, J_dot = plug_kinematics(params, q, qd)
            if abs(np.linalg.det(J)) > 1e-3:
                np.testing.assert_allclose(plug_jacobian_inverse(J) @ J, np.eye(4), atol=1e-9)
                # The one-call evaluator of the control loop against the numpy forms of eq. 3, 5, 9.
                tm = TaskModel(params).update(q, qd)
                J_inv = np.linalg.inv(J)
                M_X = J_inv.T @ ref.M_theta @ J_inv
                c_X = J_inv.T @ ref.c_theta - M_X @ J_dot @ qd
                pairs = [(tm.X, X), (tm.X_dot, J @ qd), (tm.J, J), (tm.J_dot, J_dot), (tm.J_inv, J_inv)]
                pairs += [(tm.M_theta, ref.M_theta), (tm.c_theta, ref.c_theta), (tm.M_X, M_X), (tm.c_X, c_X)]
                for got, want in pairs:
                    assert np.abs(got - want).max() <= 1e-9 * max(1.0, np.abs(want).max())


def test_payload_motion_matches_the_com_jacobian():
    """The compiled payload motion (the oracle's plug-inertia estimate) vs J_v [xb_dot, qd], xb_dot from P = 0."""
    from spacerobot_mj.model import TABLE1, payload_motion
    from spacerobot_mj.model.dynamics import _com_jacobians, _rot, chain_state

    params = TABLE1.perturbed(0.9, 1.2, 0.02)
    rng = np.random.default_rng(11)
    for _ in range(50):
        q, qd = rng.uniform(-np.pi, np.pi, 4), rng.uniform(-1.5, 1.5, 4)
        cs = chain_state(params, q)
        v_ref = _com_jacobians(cs)[-1] @ np.concatenate([base_velocity(params, q, qd), qd])
        wrist = cs.o[3] + _rot(cs.phi[3:4], np.array([[0.0, params.links[2].length]]))[0]
        v, w, r = payload_motion(params, q, qd)
        assert np.abs(v - v_ref).max() <= 1e-12 and abs(w - qd.sum()) <= 1e-15
        assert np.abs(r - (cs.p[-1] - wrist)).max() <= 1e-15


def test_chain_kernel_matches_chain_state():
    """The one compiled forward kinematics of the chain (hinge centres, CoMs, absolute angles) vs its numpy
    reference, with the payload lumped into link 3 as the kernels hold it."""
    from dataclasses import replace

    from spacerobot_mj.model import TABLE1
    from spacerobot_mj.model.dynamics import chain_kernel, chain_state, pack

    def off_axis(b):  # every CoM off its body's axis, so both components of the rotation count
        return replace(b, com=(b.com[0] + 0.03, b.com[1]))

    skewed = replace(TABLE1, carrier=off_axis(TABLE1.carrier), links=tuple(off_axis(b) for b in TABLE1.links),
                     payload=off_axis(TABLE1.payload))  # fmt: skip
    rng = np.random.default_rng(12)
    for params in (skewed, skewed.without_payload(), TABLE1.perturbed(0.9, 1.2, 0.02)):
        model = pack(params)
        for _ in range(50):
            q = rng.uniform(-np.pi, np.pi, 4)
            phi, o, r, seg = np.empty(4), np.empty((4, 2)), np.empty((4, 2)), np.empty((3, 2))
            chain_kernel(model, q, phi, o, r, seg)
            cs = chain_state(params, q)
            p_ref = cs.p[:4].copy()
            if params.payload is not None:  # link 3 and the payload as one body
                m = cs.mass[3:]
                p_ref[3] = (m[:, None] * cs.p[3:]).sum(axis=0) / m.sum()
            assert np.abs(phi - cs.phi[:4]).max() <= POS_TOL
            assert np.abs(o - cs.o).max() <= POS_TOL
            assert np.abs(seg - np.diff(cs.o, axis=0)).max() <= POS_TOL
            assert np.abs(o + r - p_ref).max() <= POS_TOL
