"""The controllers' model of the spatial robot, on Pinocchio: free-floating reduced dynamics and tip kinematics.

Built from :data:`~spacerobot_mj.model.spatial_params.SPATIAL_TABLE1` (the set the ground-truth MJCF is written
from), never from MuJoCo; this module does not import ``mujoco``. Algorithms: Pinocchio's CRBA (M), RNEA
(``nle``: the bias), frame Jacobians and their time variation (Carpentier et al. 2019, "The Pinocchio C++
library").

Notation (Liu & Chen 2023, sec. 2.1, carried over to 3-D; Umetani & Yoshida 1989 for the generalized Jacobian):

| symbol | meaning | size |
|---|---|---|
| q | Pinocchio configuration: carrier position r0 [m], quaternion (x, y, z, w), arm angles theta [rad] | 13 |
| v | carrier velocity v_b [m/s] and angular velocity omega0 [rad/s], both in the carrier frame; theta_dot | 12 |
| v_b, v_theta | v[0:3] (eliminated), v[3:12] = (omega0, theta_dot) (the actuated coordinates) | 3, 9 |
| M, c | mass matrix, bias (Coriolis and centrifugal; zero gravity) in v: M dv/dt + c = tau | 12x12, 12 |
| M11, M12, M22 | blocks of M split as (v_b, v_theta); M11 = m_tot I | |
| P | total linear momentum, world frame [kg m/s]; P = R0 (M11 v_b + M12 v_theta) | 3 |
| M_theta, c_theta | reduced dynamics M_theta d(v_theta)/dt + c_theta = tau_theta | 9x9, 9 |
| J_tip | tip twist (v_tip, omega_tip), world-aligned, as a function of v | 6x12 |
| J_gen | generalized Jacobian: tip twist from v_theta at P = 0 | 6x9 |
| J_rel | tip twist relative to the carrier, in the carrier frame, from theta_dot | 6x6 |

Reduced dynamics (Liu & Chen 2023, eq. 2-3 with the exact bias of docs/model.md, reading 8 of
docs/paper-reading.md): the base's translation is unactuated, tau_b = 0, so eliminating dv_b/dt from the first
block row of M dv/dt + c = tau gives

    M_theta = M22 - M21 M11^-1 M12,    c_theta = c2 - M21 M11^-1 c1,

with c evaluated at the full velocity whose base part follows from the momentum: v_b = M11^-1 (R0^T P - M12
v_theta) (P = 0 from rest: the system's centre of mass is fixed). The same elimination gives the generalized
Jacobian J_gen = J_tip[:, 3:] - J_tip[:, :3] M11^-1 M12 (Umetani & Yoshida 1989, eq. 13).

MuJoCo's free joint orders the same quantities differently: qpos stores the quaternion (w, x, y, z) and qvel[0:3]
is the linear velocity in the WORLD frame (qvel[3:6] the angular velocity in the body frame, as here).
:func:`state_from_mujoco` / :func:`state_to_mujoco` map states both ways and :func:`velocity_map` gives T with
qvel = T v; :func:`to_mujoco_coordinates` maps M, c and Jacobians (tests/test_spatial_dynamics.py).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ._jit import njit
from .spatial_params import ARM_JOINTS, SPATIAL_TABLE1, SpatialRobotParams

__all__ = [
    "NQ",
    "NV",
    "SpatialModel",
    "build_pinocchio_model",
    "skew",
    "state_from_mujoco",
    "state_to_mujoco",
    "to_mujoco_coordinates",
    "velocity_map",
]

NQ, NV = 13, 12  # Pinocchio configuration and velocity sizes: free flyer (7, 6) + six revolute joints
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def build_pinocchio_model(p: SpatialRobotParams = SPATIAL_TABLE1, holding: bool = True) -> pin.Model:
    """The Pinocchio model of parameter set ``p``: a free-flyer carrier (its fixture lumped in, at rest), six
    revolute joints about the parameter set's axes, inertias at the CoMs, and the plug (when ``holding``) lumped
    into the last link. Frames: ``carrier``, ``o1``, ``gripper``, ``wrist`` (= gripper), ``plug_tip`` (B_t; the
    gripper when not holding), one per joint."""
    model = pin.Model()
    model.name = "spatial_robot"
    model.gravity = pin.Motion.Zero()  # zero gravity in orbit (Pinocchio's default is -9.81 z)
    root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "carrier_free")
    m0, c0, I0 = p.rigid_carrier()
    model.appendBodyToJoint(root, pin.Inertia(m0, c0, I0), pin.SE3.Identity())
    model.addFrame(pin.Frame("carrier", root, pin.SE3.Identity(), pin.FrameType.BODY))
    model.addFrame(pin.Frame("o1", root, pin.SE3(np.eye(3), np.array(p.o1)), pin.FrameType.OP_FRAME))
    parent = root
    for link, name in zip(p.links, ARM_JOINTS):
        assert link.axis is not None
        jid = model.addJoint(
            parent, pin.JointModelRevoluteUnaligned(np.array(link.axis, dtype=float)),
            pin.SE3(np.eye(3), np.array(link.pos, dtype=float)), name,
        )  # fmt: skip
        inertia = pin.Inertia(link.mass, np.array(link.com), np.diag(link.inertia))
        model.appendBodyToJoint(jid, inertia, pin.SE3.Identity())
        model.addFrame(pin.Frame(link.name, jid, pin.SE3.Identity(), pin.FrameType.BODY))
        parent = jid
    grip = np.array(p.gripper, dtype=float)
    plug_origin = grip + np.array(p.plug.pos)
    if holding:
        plug_inertia = pin.Inertia(p.plug.mass, np.array(p.plug.com), np.diag(p.plug.inertia))
        model.appendBodyToJoint(parent, plug_inertia, pin.SE3(np.eye(3), plug_origin))
    for name, pos in (("gripper", grip), ("wrist", grip)):
        model.addFrame(pin.Frame(name, parent, pin.SE3(np.eye(3), pos), pin.FrameType.OP_FRAME))
    tip = plug_origin + np.array([0.0, p.tool_length, 0.0]) if holding else grip
    model.addFrame(pin.Frame("plug_tip", parent, pin.SE3(np.eye(3), tip), pin.FrameType.OP_FRAME))
    return model


_LOWER = np.tril_indices(NV, -1)


def _symmetric(M_upper: np.ndarray) -> np.ndarray:
    """The full mass matrix from CRBA's upper triangle (a copy; the lower one mirrored)."""
    M = M_upper.copy()
    M[_LOWER] = M.T[_LOWER]
    return M


@njit
def reduce_kernel(M_upper, c, M, M_theta, c_theta) -> None:  # pragma: no cover - compiled
    """The free-floating reduction of :meth:`SpatialModel.update_task` at zero linear momentum: M (12x12) the full
    mass matrix from CRBA's upper triangle, M_theta = M22 - M21 M12 / m, c_theta = c2 - M21 c1 / m (M11 = m I3; Liu &
    Chen 2023, eq. 2-3). Writes M, M_theta (9x9), c_theta (9); :func:`reduce_reference` is its numpy reference."""
    n = M_upper.shape[0]
    for i in range(n):
        for j in range(n):
            M[i, j] = M_upper[i, j] if i <= j else M_upper[j, i]
    inv_m = 1.0 / M[0, 0]
    for i in range(n - 3):
        for j in range(n - 3):
            acc = M[3 + i, 0] * M[0, 3 + j] + M[3 + i, 1] * M[1, 3 + j] + M[3 + i, 2] * M[2, 3 + j]
            M_theta[i, j] = M[3 + i, 3 + j] - inv_m * acc
        c_theta[i] = c[3 + i] - inv_m * (M[3 + i, 0] * c[0] + M[3 + i, 1] * c[1] + M[3 + i, 2] * c[2])


def reduce_reference(M_upper: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`reduce_kernel` in numpy: (M, M_theta, c_theta)."""
    M = _symmetric(M_upper)
    inv_m = 1.0 / M[0, 0]
    M21 = M[3:, 0:3]
    return M, M[3:, 3:] - inv_m * (M21 @ M[0:3, 3:]), c[3:] - inv_m * (M21 @ c[0:3])


@njit
def _sensed_state(quat_wxyz, omega_body, q_arm, qd_arm, x, v) -> None:  # pragma: no cover - compiled
    """Pinocchio's (q, v) of a sensed state, base position and velocity 0, the quaternion normalised."""
    x[3], x[4], x[5], x[6] = quat_wxyz[1], quat_wxyz[2], quat_wxyz[3], quat_wxyz[0]
    s = 1.0 / np.sqrt(x[3] * x[3] + x[4] * x[4] + x[5] * x[5] + x[6] * x[6])
    for i in range(3, 7):
        x[i] *= s
    for i in range(6):
        x[7 + i] = q_arm[i]
        v[6 + i] = qd_arm[i]
    for i in range(3):
        x[i] = 0.0
        v[i] = 0.0
        v[3 + i] = omega_body[i]


def sensed_state_reference(quat_wxyz, omega_body, q_arm, qd_arm) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_sensed_state` in numpy: Pinocchio's (q, v) of a sensed state (base position and velocity 0)."""
    quat = np.asarray(quat_wxyz, dtype=float)
    quat = quat / np.linalg.norm(quat)
    q = np.concatenate([np.zeros(3), quat[[1, 2, 3, 0]], q_arm])
    v = np.concatenate([np.zeros(3), omega_body, qd_arm])
    return q, v


def skew(w: np.ndarray) -> np.ndarray:
    """[w]x, the cross-product matrix of a 3-vector."""
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def state_from_mujoco(
    qpos_free: np.ndarray, qvel_free: np.ndarray, q_arm: np.ndarray, qd_arm: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Pinocchio (q, v) of a MuJoCo state: the free joint's qpos (position [m], quaternion (w, x, y, z)) and qvel
    (world linear velocity [m/s], body angular velocity [rad/s]), the arm's angles [rad] and rates [rad/s]."""
    quat_wxyz = np.asarray(qpos_free[3:7], dtype=float)
    quat_wxyz = quat_wxyz / np.linalg.norm(quat_wxyz)
    q = np.concatenate([qpos_free[0:3], quat_wxyz[[1, 2, 3, 0]], q_arm])
    R0 = pin.Quaternion(quat_wxyz[0], *quat_wxyz[1:]).toRotationMatrix()
    v = np.concatenate([R0.T @ np.asarray(qvel_free[0:3]), qvel_free[3:6], qd_arm])
    return q, v


def state_to_mujoco(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The inverse of :func:`state_from_mujoco`: (qpos_free (7), qvel_free (6), q_arm (6), qd_arm (6))."""
    x, y, z, w = q[3:7]
    R0 = pin.Quaternion(w, x, y, z).toRotationMatrix()
    qpos_free = np.concatenate([q[0:3], [w, x, y, z]])
    qvel_free = np.concatenate([R0 @ v[0:3], v[3:6]])
    return qpos_free, qvel_free, np.array(q[7:NQ]), np.array(v[6:NV])


def velocity_map(q: np.ndarray) -> np.ndarray:
    """T (12x12) with MuJoCo's velocity qvel = T v: blockdiag(R0, I3, I6) (R0: the carrier's rotation)."""
    T = np.eye(NV)
    x, y, z, w = q[3:7]
    T[0:3, 0:3] = pin.Quaternion(w, x, y, z).toRotationMatrix()
    return T


def to_mujoco_coordinates(
    q: np.ndarray, v: np.ndarray, M: np.ndarray | None = None, c: np.ndarray | None = None, J: np.ndarray | None = None
) -> dict[str, np.ndarray]:
    """M, c and a Jacobian J (rows x 12) in MuJoCo's velocity coordinates qvel = T v.

    Kinetic energy and power give M_mj = T^-T M T^-1 and J_mj = J T^-1; the bias also takes the rate of T:
    d(qvel)/dt = T dv/dt + dT/dt v, so c_mj = T^-T c - M_mj (dT/dt) v, with dT/dt v = (R0 (omega0 x v_b), 0)."""
    T = velocity_map(q)
    Ti = T.T.copy()  # T is orthogonal (a rotation block and identities)
    out: dict[str, np.ndarray] = {}
    if M is not None:
        out["M"] = Ti.T @ M @ Ti
    if c is not None:
        if M is None:
            raise ValueError("the bias's map needs M")
        dTv = np.zeros(NV)
        dTv[0:3] = T[0:3, 0:3] @ np.cross(v[3:6], v[0:3])
        out["c"] = Ti.T @ c - out["M"] @ dTv
    if J is not None:
        out["J"] = J @ Ti
    return out


class SpatialModel:
    """The reduced free-floating dynamics and tip kinematics at one state; :meth:`update` fills the attributes.

    Attributes after :meth:`update` (module notation table): ``q``, ``v``, ``M``, ``c``, ``M_theta``, ``c_theta``,
    ``J_tip`` (6x12), ``dJ_tip`` (6x12, its time derivative along v), ``J_gen`` (6x9), ``tip_in_world``,
    ``tip_in_carrier`` (pin.SE3), ``J_rel`` (6x6), ``dJ_rel_qd`` (6: dJ_rel/dt theta_dot), ``momentum`` (3, world).
    The "tip" is ``task_frame``: ``plug_tip`` (B_t, default) or ``gripper`` (the tracked point of a stage that
    tracks the grasp point).
    """

    def __init__(self, params: SpatialRobotParams = SPATIAL_TABLE1, holding: bool = True,
                 task_frame: str = "plug_tip") -> None:  # fmt: skip
        self.params = params
        self.model = build_pinocchio_model(params, holding)
        self.data = self.model.createData()
        self.m_tot = float(sum(i.mass for i in self.model.inertias))
        ids = {f: self.model.getFrameId(f) for f in ("carrier", "o1", "gripper", "wrist", "plug_tip")}
        if any(i >= self.model.nframes for i in ids.values()):
            raise KeyError(f"frames missing from the Pinocchio model: {ids}")
        self.frame = ids
        if task_frame not in ("plug_tip", "gripper"):
            raise ValueError(f"task_frame must be plug_tip or gripper, got {task_frame!r}")
        self._task = ids[task_frame]
        # The fixed-base view (J_rel, its rate): a second data, carrier at identity and at rest.
        self._data_rel = self.model.createData()
        self._q, self._v = np.zeros(NQ), np.zeros(NV)
        self._q_rel, self._v_rel = np.zeros(NQ), np.zeros(NV)
        self._q_rel[6] = 1.0  # the identity quaternion (x, y, z, w)

    # -- states ------------------------------------------------------------------------------
    def full_state(
        self,
        quat_wxyz: np.ndarray,
        omega_body: np.ndarray,
        q_arm: np.ndarray,
        qd_arm: np.ndarray,
        momentum_world: np.ndarray | None = None,
        position: np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) from what the robot senses: carrier attitude (w, x, y, z), body rates [rad/s], arm angles [rad],
        rates [rad/s]; the base's linear velocity from the momentum (default 0: zero-momentum start) [kg m/s].
        ``position`` [m] only places the tip in the world (the dynamics do not depend on it)."""
        quat = np.asarray(quat_wxyz, dtype=float) / np.linalg.norm(quat_wxyz)
        q = np.concatenate([np.zeros(3) if position is None else position, quat[[1, 2, 3, 0]], q_arm])
        v = np.concatenate([np.zeros(3), omega_body, qd_arm])
        v[0:3] = self.base_velocity(q, v[3:], momentum_world)
        return q, v

    def base_velocity(self, q: np.ndarray, v_theta: np.ndarray, momentum_world: np.ndarray | None = None) -> np.ndarray:
        """v_b [m/s, carrier frame] = M11^-1 (R0^T P - M12 v_theta) (module docstring)."""
        M = self._crba(q)
        P_local = np.zeros(3) if momentum_world is None else velocity_map(q)[0:3, 0:3].T @ momentum_world
        return np.linalg.solve(M[0:3, 0:3], P_local - M[0:3, 3:] @ v_theta)

    def _crba(self, q: np.ndarray) -> np.ndarray:
        return _symmetric(pin.crba(self.model, self.data, q))

    # -- the model at one state ----------------------------------------------------------------
    def update(self, q: np.ndarray, v: np.ndarray) -> SpatialModel:
        """Evaluate everything at Pinocchio state (q, v) (v's base part as given: see :meth:`full_state`)."""
        model, data = self.model, self.data
        self.q, self.v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        M = self._crba(self.q)
        c = pin.nonLinearEffects(model, data, self.q, self.v)
        self.M, self.c = M, c.copy()
        M11_inv_M12 = np.linalg.solve(M[0:3, 0:3], M[0:3, 3:])
        self.M_theta = M[3:, 3:] - M[3:, 0:3] @ M11_inv_M12
        self.c_theta = c[3:] - M[3:, 0:3] @ np.linalg.solve(M[0:3, 0:3], c[0:3])
        R0 = velocity_map(self.q)[0:3, 0:3]
        self.momentum = R0 @ (M[0:3, :] @ self.v)
        pin.computeJointJacobians(model, data, self.q)
        pin.computeJointJacobiansTimeVariation(model, data, self.q, self.v)
        pin.updateFramePlacements(model, data)
        f = self._task
        self.J_tip = pin.getFrameJacobian(model, data, f, _LWA)
        self.dJ_tip = pin.getFrameJacobianTimeVariation(model, data, f, _LWA)
        self.J_gen = self.J_tip[:, 3:] - self.J_tip[:, 0:3] @ M11_inv_M12
        self.tip_in_world = data.oMf[f].copy()
        self.tip_in_carrier = data.oMf[self.frame["carrier"]].actInv(data.oMf[f])
        self._relative(self.q[7:], self.v[6:])
        return self

    def update_task(
        self, quat_wxyz: np.ndarray, omega_body: np.ndarray, q_arm: np.ndarray, qd_arm: np.ndarray
    ) -> SpatialModel:
        """What a task-space controller needs at a sensed state at zero linear momentum, the lean way: ``M_theta``,
        ``c_theta``, ``R0`` (the carrier's attitude), ``tip_in_carrier``, ``J_rel``, ``dJ_rel_qd`` (the same values
        as :meth:`full_state` + :meth:`update`, tests/test_spatial_dynamics.py; the world Jacobians are not
        computed). The base velocity follows from P = 0 through the centre of mass: with v_b = 0 the CoM moves at
        v_com,0, and a base velocity adds R0 v_b to every point, so v_b = -R0^T v_com,0; M11 = m_tot I3, so the
        reduction of the module docstring needs no solve."""
        model, data = self.model, self.data
        x, v = self._q, self._v
        _sensed_state(quat_wxyz, omega_body, q_arm, qd_arm, x, v)
        pin.centerOfMass(model, data, x, v)
        self.R0 = R0 = data.oMi[1].rotation.copy()
        v[0:3] = -(R0.T @ data.vcom[0])
        M, self.M_theta, self.c_theta = np.empty((NV, NV)), np.empty((NV - 3, NV - 3)), np.empty(NV - 3)
        M_upper = pin.crba(model, data, x)
        c = pin.nonLinearEffects(model, data, x, v)  # leaves CRBA's data.M as it is
        reduce_kernel(M_upper, c, M, self.M_theta, self.c_theta)
        self.q, self.v, self.M, self.c = x, v, M, c
        self._relative(x[7:], v[6:])
        self.tip_in_carrier = self._data_rel.oMf[self._task]
        return self

    def _relative(self, q_arm: np.ndarray, qd_arm: np.ndarray) -> None:
        """J_rel and dJ_rel/dt theta_dot: the arm with the carrier held at the identity (it depends on theta only)."""
        model, d = self.model, self._data_rel
        q, v = self._q_rel, self._v_rel  # the carrier at the identity and at rest
        q[7:], v[6:] = q_arm, qd_arm
        pin.computeJointJacobiansTimeVariation(model, d, q, v)  # the joints' Jacobians too (data.J)
        pin.updateFramePlacements(model, d)
        f = self._task
        self.J_rel = pin.getFrameJacobian(model, d, f, _LWA)[:, 6:]
        self.dJ_rel_qd = pin.getFrameJacobianTimeVariation(model, d, f, _LWA)[:, 6:] @ qd_arm

    def frame_pose(self, name: str) -> pin.SE3:
        """World pose of a frame at the last :meth:`update`."""
        return self.data.oMf[self.frame[name]].copy()

    def reduced_acceleration(self, tau_theta: np.ndarray) -> np.ndarray:
        """d(v_theta)/dt = M_theta^-1 (tau_theta - c_theta) at the last :meth:`update` [rad/s²]."""
        return np.linalg.solve(self.M_theta, np.asarray(tau_theta) - self.c_theta)
