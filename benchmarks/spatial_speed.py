"""Raw physics speed of the spatial robot with the plug in the pads (MuJoCo alone, no controller).

    nice -n 10 python benchmarks/spatial_speed.py [--steps 5000] [--repeats 5]

The insertion scene, the plug on the hole axis 30 mm deep with the four pads clamped on it (4 contacts), RK4 at
1 ms, constant torques: ``mj_step(m, d, N)`` in C, and a Python loop of ``mj_step`` + ``mj_forward`` (what a
loop that reads sensors each step pays), with noslip off (sliding friction) and on (a static hold). The planar
scene in the same state (two pads, docs/benchmarks.md) is timed alongside, since the machine is shared. Best of
``--repeats``.
"""

from __future__ import annotations

import argparse
import json
import time

import mujoco

from spacerobot_mj.rigs.calibrate import aligned_arm_angles, arm_dims
from spacerobot_mj.rigs.spatial_calibrate import aligned_pitch_angles
from spacerobot_mj.sim.friction import FrictionFixture, FrictionProfile
from spacerobot_mj.sim.mjcf import ModelIndex, build_spec
from spacerobot_mj.sim.spatial_friction import SpatialFrictionFixture
from spacerobot_mj.sim.spatial_model import load_spatial_model


def spatial_state():
    model, ix = load_spatial_model("insertion")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    th = aligned_pitch_angles(depth=0.03)
    data.qpos[ix.qpos_arm] = [0.0, th[0], th[1], 0.0, th[2], 0.0]
    fixture = SpatialFrictionFixture(model, ix, FrictionProfile("constant", kinetic_n=9.5))
    fixture.reset(data)
    for _ in range(200):  # the clamps engage
        fixture.update(data, data.time)
        mujoco.mj_step(model, data)
    return model, data


def planar_state():
    spec = build_spec("insertion")
    th = aligned_arm_angles(arm_dims(spec), depth=0.03)
    model = spec.compile()
    ix = ModelIndex.build(model, "insertion")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    data.qpos[ix.qpos_theta] = [0.0, *th]
    fixture = FrictionFixture(model, ix, FrictionProfile("constant", kinetic_n=9.5))
    fixture.reset(data)
    for _ in range(200):
        fixture.update(data, data.time)
        mujoco.mj_step(model, data)
    return model, data


def rate(model, data, steps: int, repeats: int, python_loop: bool) -> float:
    best = float("inf")
    qpos, qvel, act = data.qpos.copy(), data.qvel.copy(), data.act.copy()
    for _ in range(repeats):
        data.qpos[:], data.qvel[:], data.act[:] = qpos, qvel, act
        mujoco.mj_forward(model, data)
        t0 = time.perf_counter()
        if python_loop:
            for _ in range(steps):
                mujoco.mj_step(model, data)
                mujoco.mj_forward(model, data)
        else:
            mujoco.mj_step(model, data, steps)
        best = min(best, time.perf_counter() - t0)
    return steps / best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", help="write the figures here")
    a = ap.parse_args()
    out = {}
    for name, make in (("spatial", spatial_state), ("planar", planar_state)):
        model, data = make()
        mujoco.mj_forward(model, data)
        row = {"ncon": int(data.ncon), "nv": int(model.nv)}
        for noslip in (0, int(model.opt.noslip_iterations) or 5):
            model.opt.noslip_iterations = noslip
            key = "noslip" if noslip else "sliding"
            row[f"{key}_c_steps_per_s"] = rate(model, data, a.steps, a.repeats, False)
            row[f"{key}_python_steps_per_s"] = rate(model, data, a.steps // 5, a.repeats, True)
        out[name] = row
        print(name, {k: (round(v) if isinstance(v, float) else v) for k, v in row.items()})
    if a.json:
        with open(a.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
