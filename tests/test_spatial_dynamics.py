"""The controllers' Pinocchio model of the spatial robot against MuJoCo's ground truth (frames and orderings mapped).

Two independent implementations (MuJoCo's CRB and RNE on the MJCF, Pinocchio's CRBA and RNEA on a model built
in code from the parameter set), finite differences for the Jacobian rates, and MuJoCo's free-floating response
for the reduced dynamics and the generalized Jacobian. The MJCF's pads are made rigid (``rigid_pads=True``):
the controllers' model lumps them into the carrier.
"""

import mujoco
import numpy as np
import pinocchio as pin  # a dependency (pyproject): a broken install fails here, it is not skipped
import pytest

from spacerobot_mj.model.spatial import (
    SpatialModel,
    state_from_mujoco,
    state_to_mujoco,
    to_mujoco_coordinates,
    velocity_map,
)
from spacerobot_mj.model.spatial_params import SPATIAL_TABLE1  # noqa: E402
from spacerobot_mj.sim.spatial_model import load_spatial_model, momentum  # noqa: E402

N_STATES = 20  # random states of the M and bias checks (the count)
M_REL_TOL = 1e-10  # the bar; CRB vs CRBA agree to ~1e-15 (round-off of the same sums in another order)
BIAS_REL_TOL = 1e-10  # the bar; RNE vs RNEA, same
POSE_TOL = 1e-12  # [m] and [-] (rotation matrix entries): forward kinematics, two implementations
JAC_TOL = 1e-12  # Jacobian entries [m] or [-]: two implementations of the same geometry
FD_H = 1e-6  # [s] central-difference step along a motion
FD_REL_TOL = 1e-6  # central differences: O(h²) truncation + round-off/h ~ 1e-10 relative; generous
ACC_REL_TOL = 1e-9  # MuJoCo's free-floating accelerations vs M_theta^-1 (tau - c_theta): a 12x12 and a 3x3 solve
GEN_JAC_REL_TOL = 1e-9  # tip twist from J_gen vs MuJoCo's, along a simulated motion (momentum ~1e-13 there)


@pytest.fixture(scope="module")
def rigid():
    model, ix = load_spatial_model("insertion", rigid_pads=True)
    return model, ix, mujoco.MjData(model), SpatialModel(SPATIAL_TABLE1)


def _random_state(model, ix, data, rng, speed=1.0):
    """A random pose and velocity of the rigid-pad robot, forwarded."""
    quat = rng.normal(size=4)
    data.qpos[ix.qpos_free] = np.concatenate([rng.uniform(-1, 1, 3), quat / np.linalg.norm(quat)])
    data.qpos[ix.qpos_arm] = rng.uniform(-np.pi, np.pi, 6)
    data.qvel[:] = rng.uniform(-speed, speed, model.nv)
    mujoco.mj_forward(model, data)


def _pin_state(ix, data):
    return state_from_mujoco(data.qpos[ix.qpos_free], data.qvel[ix.dof_free], data.qpos[ix.qpos_arm],
                             data.qvel[ix.dof_arm])  # fmt: skip


def _dofs(ix):
    return np.concatenate([ix.dof_free, ix.dof_arm])


def test_state_mapping_round_trip_and_velocity_map(rigid):
    """MuJoCo -> Pinocchio -> MuJoCo is the identity; qvel = T v; and Pinocchio's base velocity is MuJoCo's world
    velocity rotated into the carrier frame (its position and quaternion as MuJoCo's, reordered)."""
    model, ix, data, _ = rigid
    rng = np.random.default_rng(1)
    for _ in range(5):
        _random_state(model, ix, data, rng)
        q, v = _pin_state(ix, data)
        back = state_to_mujoco(q, v)
        for a, b in zip(back, (data.qpos[ix.qpos_free], data.qvel[ix.dof_free], data.qpos[ix.qpos_arm],
                               data.qvel[ix.dof_arm])):  # fmt: skip
            np.testing.assert_allclose(a, b, atol=1e-15)
        np.testing.assert_allclose(velocity_map(q) @ v, data.qvel[_dofs(ix)], atol=1e-15)
        R0 = data.xmat[ix.body_carrier].reshape(3, 3)
        np.testing.assert_allclose(pin.Quaternion(q[6], *q[3:6]).toRotationMatrix(), R0, atol=1e-15)


def test_mass_matrix_matches_mj_fullM(rigid):
    model, ix, data, sm = rigid
    rng = np.random.default_rng(2)
    dofs, worst = _dofs(ix), 0.0
    M_mj = np.zeros((model.nv, model.nv))
    for _ in range(N_STATES):
        _random_state(model, ix, data, rng)
        q, v = _pin_state(ix, data)
        sm.update(q, v)
        mujoco.mj_fullM(model, data, M_mj)
        ref = M_mj[np.ix_(dofs, dofs)]
        err = np.abs(to_mujoco_coordinates(q, v, M=sm.M)["M"] - ref).max() / np.abs(ref).max()
        worst = max(worst, err)
    assert worst <= M_REL_TOL, worst


def test_bias_matches_qfrc_bias(rigid):
    model, ix, data, sm = rigid
    rng = np.random.default_rng(3)
    dofs, worst = _dofs(ix), 0.0
    for _ in range(N_STATES):
        _random_state(model, ix, data, rng)
        q, v = _pin_state(ix, data)
        sm.update(q, v)
        ref = data.qfrc_bias[dofs]
        err = np.abs(to_mujoco_coordinates(q, v, M=sm.M, c=sm.c)["c"] - ref).max() / np.abs(ref).max()
        worst = max(worst, err)
    assert worst <= BIAS_REL_TOL, worst


def test_tip_pose_matches_sites(rigid):
    """World poses of plug_tip, gripper, o1 and the tip relative to the carrier, against MuJoCo's sites."""
    model, ix, data, sm = rigid
    rng = np.random.default_rng(4)
    for _ in range(N_STATES):
        _random_state(model, ix, data, rng)
        sm.update(*_pin_state(ix, data))
        for frame, site in (("plug_tip", ix.site_tip), ("gripper", ix.site_gripper), ("o1", ix.site_o1)):
            T = sm.frame_pose(frame)
            np.testing.assert_allclose(T.translation, data.site_xpos[site], atol=POSE_TOL)
            np.testing.assert_allclose(T.rotation, data.site_xmat[site].reshape(3, 3), atol=POSE_TOL)
        R0 = data.xmat[ix.body_carrier].reshape(3, 3)
        rel = R0.T @ (data.site_xpos[ix.site_tip] - data.xpos[ix.body_carrier])
        np.testing.assert_allclose(sm.tip_in_carrier.translation, rel, atol=POSE_TOL)


def test_tip_jacobian_matches_mj_jacSite(rigid):
    model, ix, data, sm = rigid
    rng = np.random.default_rng(5)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(N_STATES):
        _random_state(model, ix, data, rng)
        q, v = _pin_state(ix, data)
        sm.update(q, v)
        mujoco.mj_jacSite(model, data, jp, jr, ix.site_tip)
        J_mj = np.vstack([jp, jr])[:, _dofs(ix)]
        np.testing.assert_allclose(to_mujoco_coordinates(q, v, J=sm.J_tip)["J"], J_mj, atol=JAC_TOL)


def _mj_jacobian_in_pin_coordinates(model, ix, data, qpos, qvel):
    """MuJoCo's tip Jacobian at (qpos, qvel), mapped into Pinocchio's velocity coordinates: J_pin = J_mj T."""
    data.qpos[:], data.qvel[:] = qpos, qvel
    mujoco.mj_forward(model, data)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, jr, ix.site_tip)
    q, _ = _pin_state(ix, data)
    return np.vstack([jp, jr])[:, _dofs(ix)] @ velocity_map(q)


def test_tip_jacobian_rate_by_finite_differences(rigid):
    """dJ/dt along v: Pinocchio's time variation against central differences of (a) Pinocchio's own J along
    pin.integrate and (b) MuJoCo's mj_jacSite along mj_integratePos, mapped to Pinocchio's coordinates."""
    model, ix, data, sm = rigid
    rng = np.random.default_rng(6)
    for _ in range(5):
        _random_state(model, ix, data, rng)
        qpos0, qvel0 = data.qpos.copy(), data.qvel.copy()
        q, v = _pin_state(ix, data)
        sm.update(q, v)
        dJ = sm.dJ_tip.copy()
        scale = np.abs(dJ).max()
        Jp = [sm.update(pin.integrate(sm.model, q, s * FD_H * v), v).J_tip.copy() for s in (1, -1)]
        fd_pin = (Jp[0] - Jp[1]) / (2 * FD_H)
        assert np.abs(fd_pin - dJ).max() <= FD_REL_TOL * scale
        Jm = []
        for s in (1, -1):
            qp = qpos0.copy()
            mujoco.mj_integratePos(model, qp, qvel0, s * FD_H)
            Jm.append(_mj_jacobian_in_pin_coordinates(model, ix, data, qp, qvel0))
        # MuJoCo's path (constant qvel) and Pinocchio's (constant v) leave q with the same velocity qvel = T v:
        # the central difference of J_mj T along MuJoCo's path is d(J_pin)/dt + O(h²).
        fd_mj = (Jm[0] - Jm[1]) / (2 * FD_H)
        assert np.abs(fd_mj - dJ).max() <= FD_REL_TOL * scale


def test_relative_jacobian_and_rate(rigid):
    """J_rel maps theta_dot to the tip twist relative to the carrier, in the carrier frame; dJ_rel theta_dot by
    central differences of J_rel along theta."""
    model, ix, data, sm = rigid
    rng = np.random.default_rng(7)
    for _ in range(5):
        _random_state(model, ix, data, rng)
        q, v = _pin_state(ix, data)
        sm.update(q, v)
        J_rel, rate = sm.J_rel.copy(), sm.dJ_rel_qd.copy()
        # relative twist by MuJoCo: tip velocity minus the carrier's rigid motion at the tip, in the carrier frame
        R0 = data.xmat[ix.body_carrier].reshape(3, 3)
        vel = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, ix.site_tip, vel, 0)
        vc = np.zeros(6)
        mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_BODY, ix.body_carrier, vc, 0)
        r = data.site_xpos[ix.site_tip] - data.xpos[ix.body_carrier]
        v_rel = R0.T @ (vel[3:] - vc[3:] - np.cross(vc[:3], r))
        w_rel = R0.T @ (vel[:3] - vc[:3])
        np.testing.assert_allclose(J_rel @ data.qvel[ix.dof_arm], np.r_[v_rel, w_rel], atol=1e-12)
        qd = v[6:]
        Js = []
        for s in (1, -1):
            qq = q.copy()
            qq[7:] += s * FD_H * qd
            Js.append(sm.update(qq, v).J_rel.copy())
        fd = (Js[0] - Js[1]) / (2 * FD_H) @ qd
        assert np.abs(fd - rate).max() <= FD_REL_TOL * max(np.abs(rate).max(), 1.0)


def _zero_momentum_state(model, ix, data, rng, speed=1.0):
    """A random pose and (carrier rates, joint rates), the carrier's linear velocity chosen by MuJoCo's own mass
    matrix so that the total linear momentum is zero."""
    _random_state(model, ix, data, rng, speed)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    lin, rest = ix.dof_free[:3], np.concatenate([ix.dof_free[3:], ix.dof_arm])
    data.qvel[lin] = -np.linalg.solve(M[np.ix_(lin, lin)], M[np.ix_(lin, rest)] @ data.qvel[rest])
    mujoco.mj_forward(model, data)
    assert np.abs(momentum(model, data, ix)).max() < 1e-12


def test_reduced_dynamics_match_free_floating_mujoco(rigid):
    """Under random torques (attitude and joints) MuJoCo's d(omega0, theta_dot)/dt equals M_theta^-1 (tau - c_theta),
    with the model's state made from what the robot senses (attitude, rates, joints; base velocity from P = 0)."""
    model, ix, data, sm = rigid
    rng = np.random.default_rng(8)
    rest = np.concatenate([ix.dof_free[3:], ix.dof_arm])
    for _ in range(N_STATES):
        _zero_momentum_state(model, ix, data, rng)
        tau = rng.uniform(-5, 5, 9)
        data.ctrl[ix.act_robot] = tau
        mujoco.mj_forward(model, data)
        q, v = sm.full_state(data.qpos[ix.qpos_free][3:], data.qvel[ix.dof_free][3:], data.qpos[ix.qpos_arm],
                             data.qvel[ix.dof_arm], position=data.qpos[ix.qpos_free][:3])  # fmt: skip
        np.testing.assert_allclose(v, _pin_state(ix, data)[1], atol=1e-12)  # P = 0 gives MuJoCo's base velocity
        acc = sm.update(q, v).reduced_acceleration(tau)
        ref = data.qacc[rest]
        assert np.abs(acc - ref).max() <= ACC_REL_TOL * np.abs(ref).max()
        data.ctrl[:] = 0


def test_generalized_jacobian_matches_mujoco_response(rigid):
    """From rest (zero momentum), MuJoCo moves the joints and the carrier's attitude under random torques and the
    carrier floats; at each sampled instant the tip's world twist equals J_gen (omega0, theta_dot)."""
    model, ix, data, sm = rigid
    rng = np.random.default_rng(9)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    vel = np.zeros(6)
    worst = 0.0
    for k in range(2000):
        if k % 100 == 0:
            data.ctrl[ix.act_robot] = rng.uniform(-3, 3, 9)
        mujoco.mj_step(model, data)
        if k % 100 == 99:
            mujoco.mj_forward(model, data)
            sm.update(*sm.full_state(data.qpos[ix.qpos_free][3:], data.qvel[ix.dof_free][3:],
                                     data.qpos[ix.qpos_arm], data.qvel[ix.dof_arm]))  # fmt: skip
            v_theta = np.concatenate([data.qvel[ix.dof_free][3:], data.qvel[ix.dof_arm]])
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, ix.site_tip, vel, 0)
            twist = np.r_[vel[3:], vel[:3]]  # MuJoCo: (angular, linear); ours: (linear, angular)
            worst = max(worst, np.abs(sm.J_gen @ v_theta - twist).max() / np.abs(twist).max())
    assert np.abs(data.qvel[ix.dof_arm]).max() > 0.1  # the arm did move
    assert worst <= GEN_JAC_REL_TOL, worst


@pytest.mark.slow
def test_the_planar_plane_is_the_planar_robot(rigid):
    """Yaw and wrist rolls at 0: the tip relative to O1 is the planar model's X (Liu & Chen 2023, eq. 4)."""
    from spacerobot_mj.model import TABLE1, plug_pose

    _, _, _, sm = rigid
    rng = np.random.default_rng(10)
    for _ in range(10):
        th = rng.uniform(-np.pi, np.pi, 3)
        q = np.concatenate([np.zeros(3), [0, 0, 0, 1], [0.0, th[0], th[1], 0.0, th[2], 0.0]])
        sm.update(q, np.zeros(12))
        X = plug_pose(TABLE1, np.r_[0.0, th])
        o1 = np.array(SPATIAL_TABLE1.o1)
        np.testing.assert_allclose(sm.tip_in_carrier.translation - o1, [X[1], X[2], 0.0], atol=1e-12)
        R = sm.tip_in_carrier.rotation
        angle = np.arctan2(R[0, 1], R[1, 1])  # the plug axis (column y) from carrier +y, clockwise
        assert abs(np.angle(np.exp(1j * (angle - X[3])))) < 1e-12
