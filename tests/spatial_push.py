"""The free-floating spatial robot pushing (or pulling) its plug through the pads: the rig of the contact tests.

    python -m tests.spatial_push      # momentum drift and step speed of both cases at dt 1 and 0.5 ms

The arm holds the plug on the hole axis with a task-space PD at the tip (the gripper in the extraction: the plug is
free until the grasp; lateral, tilt; twist damped) and drives it
along the axis with a constant force plus a speed feedback; torques tau = J_arm^T w from MuJoCo's tip Jacobian,
each physics step. The carrier floats, its attitude held by a PD on the three attitude motors. Test scaffolding
from ground truth (not a paper controller). Linear momentum from ``subtree_linvel`` after ``mj_forward``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import mujoco
import numpy as np

from spacerobot_mj.rigs.spatial_calibrate import aligned_pitch_angles
from spacerobot_mj.sim.friction import FrictionProfile
from spacerobot_mj.sim.spatial_friction import SpatialFrictionFixture
from spacerobot_mj.sim.spatial_model import close_grasp, load_spatial_model, momentum, place_plug_in_hole

K_LAT, D_LAT = 3000.0, 150.0  # [N/m], [N s/m] lateral hold of the tip on the hole axis (the planar rig's)
K_ROT, D_ROT = 30.0, 1.0  # [N m/rad], [N m s/rad] plug tilt hold, rate damping (twist included)
D_AX = 300.0  # [N s/m] axial speed feedback around the push
K_ATT, D_ATT = 200.0, 100.0  # [N m/rad], [N m s/rad] carrier attitude hold


@dataclass
class PushRun:
    """What a push or pull recorded: time [s], momentum (n, 3) [kg m/s], tip depth [m], net contact force on the
    plug (n, 3, world) [N], wrist force in the world (n, 3) [N], plug CoM acceleration (n, 3) [m/s²], fixture
    events [(t, name)], the gripper-plug relative position change after the grasp [m], wall time [s]."""

    t: list[float] = field(default_factory=list)
    p: list[np.ndarray] = field(default_factory=list)
    depth: list[float] = field(default_factory=list)
    contact: list[np.ndarray] = field(default_factory=list)
    wrist: list[np.ndarray] = field(default_factory=list)
    plug_acc: list[np.ndarray] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)
    grasp_slip_m: float = 0.0
    wall_s: float = 0.0
    steps: int = 0

    def drift(self) -> float:
        """max |p(t) - p(0)| [kg m/s] over the run."""
        p = np.array(self.p)
        return float(np.abs(p - p[0]).max())


def run(
    variant: str = "insertion",
    T: float = 2.0,
    dt: float = 0.001,
    depth0: float = 0.03,
    push_n: float = 9.5,
    v_ref: float = 0.01,
    profile: FrictionProfile | None = None,
    drive_at_s: float = 0.1,
) -> PushRun:
    """Push (``push_n`` > 0, into the hole) or pull for ``T`` [s] from a tip depth ``depth0`` [m], at a reference axial
    speed ``v_ref`` [m/s] (> 0 inward), from ``drive_at_s`` [s] on: until then the arm holds the plug still while the
    clamps engage (``spatial_friction.ENGAGE_S``). ``extraction``: the plug starts free in the hole; the grasp
    closes at ``drive_at_s``."""
    model, ix = load_spatial_model(variant)
    model.opt.timestep = dt
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    th = aligned_pitch_angles(depth=depth0)
    d.qpos[ix.qpos_arm] = [0.0, th[0], th[1], 0.0, th[2], 0.0]
    if variant == "extraction":
        place_plug_in_hole(model, d, ix, depth0)
    mujoco.mj_forward(model, d)
    fixture = SpatialFrictionFixture(model, ix, profile or FrictionProfile("constant", kinetic_n=9.5))
    fixture.reset(d)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    dof = ix.dof_arm
    lo, hi = model.actuator_ctrlrange[ix.act_arm, 0], model.actuator_ctrlrange[ix.act_arm, 1]
    plug_mass = float(model.body_mass[ix.body_plug])
    out, vel, vc, acc = PushRun(), np.zeros(6), np.zeros(6), np.zeros(6)
    rel0 = None
    site = ix.site_tip if variant == "insertion" else ix.site_gripper  # the controlled point: on the arm
    n = round(T / dt)
    t0 = time.perf_counter()
    for k in range(n):
        t = k * dt
        driving = t >= drive_at_s
        if variant == "extraction" and rel0 is None and driving:
            close_grasp(model, d, ix)
            rel0 = d.xmat[ix.body_gripper].reshape(3, 3).T @ (d.xpos[ix.body_plug] - d.xpos[ix.body_gripper])
        # -- the tip's wrench (world frame) ----------------------------------------------------
        Rm = d.site_xmat[ix.site_mouth].reshape(3, 3)
        n_in, lat = -Rm[:, 1], Rm[:, [0, 2]]
        r = d.site_xpos[site] - d.site_xpos[ix.site_mouth]
        mujoco.mj_objectVelocity(model, d, mujoco.mjtObj.mjOBJ_SITE, site, vel, 0)
        mujoco.mj_objectVelocity(model, d, mujoco.mjtObj.mjOBJ_SITE, ix.site_mouth, vc, 0)
        v_rel = vel[3:] - vc[3:] - np.cross(vc[:3], r)
        w_rel = vel[:3] - vc[:3]
        f = -K_LAT * lat @ (lat.T @ r) - D_LAT * lat @ (lat.T @ v_rel)
        if driving:
            f += (push_n + D_AX * (v_ref - v_rel @ n_in)) * n_in
        elif variant == "insertion":
            f -= D_AX * (v_rel @ n_in) * n_in  # hold still
        y_plug = d.site_xmat[site].reshape(3, 3)[:, 1]
        m = K_ROT * np.cross(y_plug, n_in) - D_ROT * w_rel
        mujoco.mj_jacSite(model, d, jp, jr, site)
        d.ctrl[ix.act_arm] = np.clip(jp[:, dof].T @ f + jr[:, dof].T @ m, lo, hi)
        # -- the carrier's attitude (body frame) -----------------------------------------------
        quat = d.qpos[ix.qpos_free[3:]]
        rotvec = np.zeros(3)
        mujoco.mju_quat2Vel(rotvec, quat, 1.0)
        d.ctrl[ix.act_attitude] = -K_ATT * rotvec - D_ATT * d.qvel[ix.dof_free[3:]]
        st = fixture.update(d, t)
        out.events += [(t, e) for e in st.events]
        mujoco.mj_step(model, d)
        mujoco.mj_forward(model, d)
        a = ix.sensor_contact
        mujoco.mj_objectAcceleration(model, d, mujoco.mjtObj.mjOBJ_BODY, ix.body_plug, acc, 0)
        Rw = d.site_xmat[ix.site_wrist].reshape(3, 3)
        out.t.append(d.time)
        out.p.append(momentum(model, d, ix).copy())
        out.depth.append(fixture.depth(d))
        out.contact.append(d.sensordata[a + 1 : a + 4].copy() if d.sensordata[a] > 0 else np.zeros(3))
        out.wrist.append(Rw @ d.sensordata[ix.sensor_wrist_force : ix.sensor_wrist_force + 3])
        out.plug_acc.append(plug_mass * acc[3:])
        if rel0 is not None:
            rel = d.xmat[ix.body_gripper].reshape(3, 3).T @ (d.xpos[ix.body_plug] - d.xpos[ix.body_gripper])
            out.grasp_slip_m = max(out.grasp_slip_m, float(np.abs(rel - rel0).max()))
    out.wall_s = time.perf_counter() - t0
    out.steps = n
    return out


EXTRACTION = FrictionProfile("extraction", kinetic_n=9.5, static_n=18.5, slope_n_per_m=100.0)


def insertion(dt: float = 0.001) -> PushRun:
    """5.1's friction: the plug slides in from 30 mm at ~10 mm/s under 9.5 N of push for 2 s."""
    return run("insertion", T=2.0, dt=dt, depth0=0.03, push_n=9.5, v_ref=0.01)


def extraction(dt: float = 0.001) -> PushRun:
    """5.3's friction: the grasp closes at 0.1 s, the arm pulls with 20 N + speed feedback (-20 mm/s): it breaks the
    18.5 N static hold and draws the plug out of the pads within 3 s."""
    return run("extraction", T=3.0, dt=dt, depth0=0.05, push_n=-20.0, v_ref=-0.02, profile=EXTRACTION)


if __name__ == "__main__":  # pragma: no cover
    for dt in (0.001, 0.0005):
        for name, f in (("insertion", insertion), ("extraction", extraction)):
            r = f(dt)
            print(
                f"{name:10s} dt {dt * 1e3:g} ms: momentum drift {r.drift():.2e} kg m/s, depth {r.depth[0]:.4f} -> "
                f"{r.depth[-1]:.4f} m, events {[e for _, e in r.events]}, grasp slip {r.grasp_slip_m:.1e} m, "
                f"{r.steps / r.wall_s:.0f} steps/s (with the Python rig)"
            )
