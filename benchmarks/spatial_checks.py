"""The spatial robot's check figures in one table: the Pinocchio model against MuJoCo, momentum, the friction.

    nice -n 10 python -m benchmarks.spatial_checks [--json benchmarks/spatial_results.json]

(from the repository root; about a minute). The same measurements as tests/test_spatial_*.py, reported as
numbers instead of asserted against their bars: M and the bias against ``mj_fullM`` / ``qfrc_bias`` at 20 random
states (relative to the largest entry), the tip pose and Jacobian against the site and ``mj_jacSite``, the Jacobian
rate against central differences of MuJoCo's Jacobian, the reduced dynamics against MuJoCo's free-floating
accelerations, the generalized Jacobian against MuJoCo's response, the linear momentum drift in contact and in
free motion, and the hole's four resistances (rigs/spatial_calibrate.py).
"""

from __future__ import annotations

import argparse
import json

import mujoco
import numpy as np

from spacerobot_mj.model.spatial import SpatialModel, state_from_mujoco, to_mujoco_coordinates, velocity_map
from spacerobot_mj.rigs import spatial_calibrate
from spacerobot_mj.sim.spatial_friction import SpatialFrictionFixture
from spacerobot_mj.sim.spatial_model import (
    close_grasp,
    load_spatial_model,
    momentum,
    place_plug_at_gripper,
    place_plug_in_hole,
)
from tests import spatial_push
from tests.test_spatial_contact import TORQUES

FD_H = 1e-6  # [s] central differences along the motion


def _random(model, ix, data, rng):
    quat = rng.normal(size=4)
    data.qpos[ix.qpos_free] = np.concatenate([rng.uniform(-1, 1, 3), quat / np.linalg.norm(quat)])
    data.qpos[ix.qpos_arm] = rng.uniform(-np.pi, np.pi, 6)
    data.qvel[:] = rng.uniform(-1, 1, model.nv)
    mujoco.mj_forward(model, data)


def _pin(ix, data):
    f = ix.dof_free
    return state_from_mujoco(data.qpos[ix.qpos_free], data.qvel[f], data.qpos[ix.qpos_arm], data.qvel[ix.dof_arm])


def dynamics_figures(n: int = 20) -> dict:
    model, ix = load_spatial_model("insertion", rigid_pads=True)
    data, sm = mujoco.MjData(model), SpatialModel()
    dofs = np.concatenate([ix.dof_free, ix.dof_arm])
    rng = np.random.default_rng(0)
    out = {k: 0.0 for k in ("M_rel", "bias_rel", "tip_pos_m", "tip_rot", "J_abs", "dJ_fd_rel", "acc_rel", "J_gen_rel")}
    Mf = np.zeros((model.nv, model.nv))
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for _ in range(n):
        _random(model, ix, data, rng)
        q, v = _pin(ix, data)
        sm.update(q, v)
        mujoco.mj_fullM(model, data, Mf)
        ref = Mf[np.ix_(dofs, dofs)]
        mp = to_mujoco_coordinates(q, v, M=sm.M, c=sm.c, J=sm.J_tip)
        out["M_rel"] = max(out["M_rel"], np.abs(mp["M"] - ref).max() / np.abs(ref).max())
        b = data.qfrc_bias[dofs]
        out["bias_rel"] = max(out["bias_rel"], np.abs(mp["c"] - b).max() / np.abs(b).max())
        out["tip_pos_m"] = max(
            out["tip_pos_m"], np.abs(sm.tip_in_world.translation - data.site_xpos[ix.site_tip]).max()
        )
        R = data.site_xmat[ix.site_tip].reshape(3, 3)
        out["tip_rot"] = max(out["tip_rot"], np.abs(sm.tip_in_world.rotation - R).max())
        mujoco.mj_jacSite(model, data, jp, jr, ix.site_tip)
        out["J_abs"] = max(out["J_abs"], np.abs(mp["J"] - np.vstack([jp, jr])[:, dofs]).max())
        # dJ/dt against central differences of MuJoCo's Jacobian (mapped: J_pin = J_mj T) along its motion
        dJ, qpos0 = sm.dJ_tip.copy(), data.qpos.copy()
        Js = []
        for s in (1, -1):
            data.qpos[:] = qpos0
            mujoco.mj_integratePos(model, data.qpos, data.qvel, s * FD_H)
            mujoco.mj_forward(model, data)
            mujoco.mj_jacSite(model, data, jp, jr, ix.site_tip)
            Js.append(np.vstack([jp, jr])[:, dofs] @ velocity_map(_pin(ix, data)[0]))
        out["dJ_fd_rel"] = max(out["dJ_fd_rel"], np.abs((Js[0] - Js[1]) / (2 * FD_H) - dJ).max() / np.abs(dJ).max())
        # reduced dynamics: zero momentum (MuJoCo's own M), random torques
        data.qpos[:] = qpos0
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, Mf)
        lin, rest = ix.dof_free[:3], np.concatenate([ix.dof_free[3:], ix.dof_arm])
        data.qvel[lin] = -np.linalg.solve(Mf[np.ix_(lin, lin)], Mf[np.ix_(lin, rest)] @ data.qvel[rest])
        tau = rng.uniform(-5, 5, 9)
        data.ctrl[ix.act_robot] = tau
        mujoco.mj_forward(model, data)
        sm.update(*sm.full_state(data.qpos[ix.qpos_free][3:], data.qvel[ix.dof_free][3:], data.qpos[ix.qpos_arm],
                                 data.qvel[ix.dof_arm]))  # fmt: skip
        acc, ref_acc = sm.reduced_acceleration(tau), data.qacc[rest]
        out["acc_rel"] = max(out["acc_rel"], np.abs(acc - ref_acc).max() / np.abs(ref_acc).max())
        data.ctrl[:] = 0
    # the generalized Jacobian along a free-floating motion from rest
    mujoco.mj_resetDataKeyframe(model, data, 0)
    vel = np.zeros(6)
    for k in range(2000):
        if k % 100 == 0:
            data.ctrl[ix.act_robot] = TORQUES * rng.uniform(-1, 1, 9)
        mujoco.mj_step(model, data)
        if k % 100 == 99:
            mujoco.mj_forward(model, data)
            sm.update(*sm.full_state(data.qpos[ix.qpos_free][3:], data.qvel[ix.dof_free][3:],
                                     data.qpos[ix.qpos_arm], data.qvel[ix.dof_arm]))  # fmt: skip
            v_theta = np.concatenate([data.qvel[ix.dof_free][3:], data.qvel[ix.dof_arm]])
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, ix.site_tip, vel, 0)
            twist = np.r_[vel[3:], vel[:3]]
            out["J_gen_rel"] = max(out["J_gen_rel"], np.abs(sm.J_gen @ v_theta - twist).max() / np.abs(twist).max())
    return {k: float(v) for k, v in out.items()}


def free_momentum(variant: str) -> float:
    model, ix = load_spatial_model(variant)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    if variant == "extraction":
        place_plug_at_gripper(model, data, ix)
        close_grasp(model, data, ix)
    rng, p0, worst = np.random.default_rng(0), momentum(model, data, ix).copy(), 0.0
    for k in range(10_000):
        if k % 50 == 0:
            data.ctrl[ix.act_robot] = TORQUES * rng.uniform(-1, 1, 9)
        mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)
        worst = max(worst, float(np.abs(momentum(model, data, ix) - p0).max()))
    return worst


def approach_momentum() -> float:
    """The plug clamped in the hole (5.3's 18.5 N static hold), the arm moving under random torques for 5 s."""
    model, ix = load_spatial_model("extraction")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    place_plug_in_hole(model, data, ix, 0.05)
    fixture = SpatialFrictionFixture(model, ix, spatial_push.EXTRACTION)
    fixture.reset(data)
    rng, p0, worst = np.random.default_rng(0), momentum(model, data, ix).copy(), 0.0
    for k in range(5000):
        if k % 50 == 0:
            data.ctrl[ix.act_robot] = TORQUES * rng.uniform(-1, 1, 9)
        fixture.update(data, data.time)
        mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)
        worst = max(worst, float(np.abs(momentum(model, data, ix) - p0).max()))
    return worst


def wrist_error(run, after_s: float = 0.15) -> float:
    """max |wrist force (world) - (m a - F_contact)| [N] after ``after_s`` [s] of a push/pull run."""
    t = np.array(run.t) > after_s
    expected = np.array(run.plug_acc)[t] - np.array(run.contact)[t]
    return float(np.abs(np.array(run.wrist)[t] - expected).max())


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--json", help="write the figures here")
    a = ap.parse_args()
    res: dict = {"dynamics": dynamics_figures()}
    push, pull = spatial_push.insertion(), spatial_push.extraction()
    res["wrist_sensor_error_n"] = {"insertion": wrist_error(push), "extraction_weld": wrist_error(pull)}
    res["momentum_kg_m_s"] = {
        "insertion_push_1ms": push.drift(),
        "extraction_grasp_pull_1ms": pull.drift(),
        "insertion_push_0.5ms": spatial_push.insertion(0.0005).drift(),
        "extraction_grasp_pull_0.5ms": spatial_push.extraction(0.0005).drift(),
        "free_10s_rigid_plug": free_momentum("insertion"),
        "free_10s_welded_plug": free_momentum("extraction"),
        "approach_5s_plug_in_hole": approach_momentum(),
    }
    fr = spatial_calibrate.calibrate_spatial(dt_list=(0.0005, 0.001))
    res["friction"] = fr["per_dt"]
    for k, v in res["dynamics"].items():
        print(f"{k:12s} {v:.2e}")
    for k, v in res["wrist_sensor_error_n"].items():
        print(f"wrist sensor vs m a - F_contact, {k:16s} {v:.2e} N")
    for k, v in res["momentum_kg_m_s"].items():
        print(f"momentum {k:28s} {v:.2e} kg m/s")
    for dt, r in fr["per_dt"].items():
        ms = f"dt {float(dt) * 1e3:g} ms"
        for s in r["segments"]:
            t, m = s["target_n"], s["measured_n"]
            err = f"{100 * (m / t - 1):+.4f} %" if t else f"{m:.1e} N"
            print(f"{ms} {s['name']:24s} target {t:7.4f} N measured {m:8.5f} N {err} ripple {s['ripple_std_n']:.1e} N")
        for s in r["static"]:
            t, b = s["target_n"], s["breakaway_n"]
            print(f"{ms} {s['name']:24s} target {t:7.4f} N breakaway {b:8.5f} N {100 * (b / t - 1):+.3f} %, "
                  f"creep {s['creep_mm_s']:.4f} mm/s")  # fmt: skip
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
