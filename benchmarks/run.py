"""Speed of the testbed against MuJoCo's own limit, measured side by side in one process.

    python benchmarks/run.py [--quick]

Writes benchmarks/results.json and benchmarks/results.md (shown in the README). Not part of the
test suite: timings depend on the machine and its load; ratios measured in one run are what count.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from spacerobot_mj.controllers import CONTROLLERS, DEFAULT_CONTROLLER  # noqa: E402
from spacerobot_mj.logging import RunSink, VideoRecorder  # noqa: E402
from spacerobot_mj.model import ReducedModel, plug_jacobian, plug_jacobian_dot, plug_pose, task_space  # noqa: E402
from spacerobot_mj.runner import run  # noqa: E402
from spacerobot_mj.scenario import load_scenario  # noqa: E402
from spacerobot_mj.sim import load_model, truth_params  # noqa: E402

HERE = Path(__file__).resolve().parent
SCENARIO = "insertion_constant_friction"


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def raw_physics(steps: int) -> float:
    model, _ = load_model()
    data = mujoco.MjData(model)

    def go():
        mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_step(model, data, steps)

    return best(go, 3)


def replay_physics() -> float:
    """mj_step driven open-loop by the torques a default 5.1 run recorded: physics with its contacts."""
    sc = load_scenario(SCENARIO)
    r = run(sc)
    model, ix = load_model()
    data = mujoco.MjData(model)
    tau = r.traj["tau"]

    def go():
        mujoco.mj_resetDataKeyframe(model, data, 0)
        for k in range(len(tau) - 1):
            data.ctrl[ix.act_robot] = tau[k]
            mujoco.mj_step(model, data)

    return best(go, 3)


def full_run(controller: str, mcap: bool) -> float:
    sc = load_scenario(SCENARIO)
    with tempfile.TemporaryDirectory() as tmp:
        sinks = [RunSink(Path(tmp), sc, mcap=True)] if mcap else []
        t = time.perf_counter()
        r = run(sc, controller, sinks=sinks)
        dt = time.perf_counter() - t
    assert r.status == "ok", r.message
    return dt


def model_calls(n: int) -> tuple[float, float]:
    model, ix = load_model(rigid_pads=True)
    data = mujoco.MjData(model)
    params = truth_params(model)
    rm = ReducedModel(params)
    q = np.array([0.01, 0.4, 1.6, 1.1])
    qd = np.array([0.01, 0.2, -0.1, 0.3])
    data.qpos[ix.qpos_theta] = q
    data.qvel[ix.dof_theta] = qd
    mujoco.mj_forward(model, data)

    def analytic():
        for _ in range(n):
            M, c = rm(q, qd)
            J = plug_jacobian(params, q)
            task_space(M, c, J, plug_jacobian_dot(params, q, qd), qd)
            plug_pose(params, q)

    M = np.zeros((model.nv, model.nv))

    def mj():
        for _ in range(n):
            mujoco.mj_fullM(model, data, M)
            M11, M12 = M[:2, :2], M[:2, 2:]
            M[2:, 2:] - M12.T @ np.linalg.solve(M11, M12)

    return best(analytic, 3) / n * 1e6, best(mj, 3) / n * 1e6


def video_fps(frames: int) -> float:
    model, _ = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    with tempfile.TemporaryDirectory() as tmp, VideoRecorder(model, Path(tmp) / "v.mp4") as rec:
        rec.frame(data)
        t = time.perf_counter()
        for _ in range(frames):
            mujoco.mj_step(model, data, 33)
            rec.frame(data)
        return frames / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="only the default controller")
    args = ap.parse_args()
    sc = load_scenario(SCENARIO)
    steps = round(sc.duration_s / sc.physics_dt_s)
    raw = raw_physics(steps)
    per = {}
    for name in [DEFAULT_CONTROLLER] if args.quick else list(CONTROLLERS):
        per[name] = {"no_mcap_s": full_run(name, False), "mcap_s": full_run(name, True)}
    full = per[DEFAULT_CONTROLLER]["mcap_s"]
    replay = replay_physics()
    a_us, m_us = model_calls(2000)
    res = {
        "scenario": SCENARIO,
        "steps": steps,
        "raw_physics_s": raw,
        "full_run_s": full,
        "full_over_raw": full / raw,
        "replay_physics_s": replay,
        "full_over_replay": full / replay,
        "real_time_factor": sc.duration_s / full,
        "model_call_us": a_us,
        "mujoco_call_us": m_us,
        "model_over_mujoco": a_us / m_us,
        "video_fps": video_fps(150),
        "per_controller": per,
        "cpu": os.cpu_count(),
        "mujoco": mujoco.__version__,
    }
    (HERE / "results.json").write_text(json.dumps(res, indent=2) + "\n")
    lines = [
        f"Measured by `python benchmarks/run.py` ({SCENARIO}, {steps} steps of 1 ms, RK4; {os.cpu_count()} cores).",
        "",
        "| what | figure | target |",
        "|---|---|---|",
        f"| raw physics: `mj_step(m, d, {steps})`, zero torques | {raw:.3f} s | the limit |",
        f"| physics replay: the run's torques open-loop, a Python loop of `mj_step` (contacts included) "
        f"| {replay:.3f} s | |",
        f"| full 5.1 run, {DEFAULT_CONTROLLER}, with MCAP | {full:.2f} s ({full / raw:.1f}× raw, "
        f"{full / replay:.1f}× replay) | ≤ 5× raw (goal 3×) |",
        f"| real-time factor | {sc.duration_s / full:.1f} | ≥ 30 |",
        f"| analytic model call (M_θ, c_θ, J_Bt, J̇_Bt, M_X, X) | {a_us:.1f} µs | ≤ 2× MuJoCo |",
        f"| MuJoCo reference (`mj_fullM` + Schur complement) | {m_us:.1f} µs ({a_us / m_us:.1f}×) | |",
        f"| video render + encode, 640×480 | {res['video_fps']:.0f} frames/s | ≥ 100 |",
        "",
        "| controller | run, no MCAP [s] | run, with MCAP [s] |",
        "|---|---|---|",
    ]
    lines += [f"| {k} | {v['no_mcap_s']:.2f} | {v['mcap_s']:.2f} |" for k, v in per.items()]
    (HERE / "results.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
