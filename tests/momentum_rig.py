"""Momentum of the free-floating robot while its plug slides in the pads (the rig of test_friction.py).

    python -m tests.momentum_rig     # the same measurement at two physics steps and three pushes

The arm holds the plug on the hole axis with a task-space PD at the tip (lateral + plug angle) and
pushes it in with a constant axial force; torques tau = J_arm^T w, recomputed every physics step
from the fixed-carrier Jacobian (good enough to keep the plug aligned; not a paper controller).
Total linear momentum = (M qvel) at the carrier x, y DOFs (root slides), evaluated after
mj_forward so that M and qvel belong to the same state (after an RK4 mj_step, M is from a stage).
"""

from __future__ import annotations

import mujoco
import numpy as np

from spacerobot_mj.rigs.calibrate import aligned_arm_angles, arm_dims
from spacerobot_mj.sim.friction import FrictionFixture, FrictionProfile
from spacerobot_mj.sim.mjcf import ModelIndex, build_spec

K_LAT, D_LAT = 3000.0, 150.0  # [N/m], [N s/m] lateral hold of the tip on the hole axis
K_ROT, D_ROT = 30.0, 1.0  # [N m/rad], [N m s/rad] plug angle hold
D_AX = 300.0  # [N s/m] axial speed feedback around the push
V_IN = 0.01  # [m/s] insertion speed (Liu & Chen 2023, 5.1)


def slide_momentum(dt=0.001, T=1.0, push_n=9.5, friction_n=9.5, depth0=0.03, spec_edit=None, settle_s=0.1):
    """Returns (max |p - p_settled| [kg m/s] while sliding, |p_settled| [kg m/s] (the jump of the
    pads closing on the plug from rest, out of equilibrium), depth travelled [m], mean slip [m/s]).
    The first ``settle_s`` [s] the arm only holds the plug (no push, zero speed) so the pads settle."""
    spec = build_spec("insertion")
    if spec_edit is not None:
        spec_edit(spec)
    spec.option.timestep = dt
    th = aligned_arm_angles(arm_dims(spec), depth=depth0)
    m = spec.compile()
    ix = ModelIndex.build(m, "insertion")
    d = mujoco.MjData(m)
    d.qpos[ix.qpos_theta] = [0.0, *th]
    d.ctrl[ix.act_clamp] = np.array(spec.keys[0].ctrl)[ix.act_clamp]
    fx = FrictionFixture(m, ix, FrictionProfile("constant", kinetic_n=friction_n))
    fx.reset(d)
    jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    Mv = np.zeros(m.nv)
    dof = ix.dof_theta[1:]
    act = ix.act_robot[1:]
    lo, hi = m.actuator_ctrlrange[act, 0], m.actuator_ctrlrange[act, 1]
    pmax, depth_start, p_ref = 0.0, fx.depth(d), None
    n_settle = round(settle_s / dt)
    for k in range(n_settle + round(T / dt)):
        sliding = k >= n_settle
        R = d.site_xmat[ix.site_mouth].reshape(3, 3)
        ax_out, lat = R[:, 1], R[:, 0]
        r = d.site_xpos[ix.site_tip] - d.site_xpos[ix.site_mouth]
        mujoco.mj_jacSite(m, d, jp, jr, ix.site_tip)
        v = jp[:, dof] @ d.qvel[dof]
        e_lat = -(r @ lat)
        # plug axis (plug body +y) should be -ax_out; angle error about z
        y_plug = d.xmat[ix.body_plug].reshape(3, 3)[:, 1]
        e_rot = np.cross(y_plug, -ax_out)[2]
        F = lat * (K_LAT * e_lat - D_LAT * (v @ lat)) - ax_out * (
            (push_n + D_AX * (V_IN + v @ ax_out)) if sliding else -D_AX * (v @ ax_out)
        )
        Mz = K_ROT * e_rot - D_ROT * (jr[2, dof] @ d.qvel[dof])
        d.ctrl[act] = np.clip(jp[:, dof].T @ F + jr[2, dof] * Mz, lo, hi)
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)
        fx.update(d, d.time)
        mujoco.mj_mulM(m, d, Mv, d.qvel)
        p = Mv[ix.dof_base].copy()
        if not sliding:
            p_ref, depth_start = p, fx.depth(d)
        else:
            pmax = max(pmax, float(np.abs(p - p_ref).max()))
    travel = fx.depth(d) - depth_start
    return pmax, float(np.abs(p_ref).max()), travel, travel / T


if __name__ == "__main__":
    for dt in (0.001, 0.0005):
        for push, fr in ((9.5, 9.5), (0.0, 0.0), (1.0, 1.0)):
            p, p0, tr, v = slide_momentum(dt=dt, push_n=push, friction_n=fr)
            print(
                f"dt {dt} push {push} N friction {fr} N: sliding max|p-p_settled| {p:.3e} kg m/s, "
                f"settle jump {p0:.3e}, travel {tr * 1e3:.2f} mm, mean slip {v * 1e3:.2f} mm/s"
            )
