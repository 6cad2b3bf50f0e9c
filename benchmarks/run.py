"""Speed of the testbed against MuJoCo's own limit, measured side by side in one process.

    python benchmarks/run.py [--quick]

Writes benchmarks/results.json and benchmarks/results.md (shown in the README). Not part of the
test suite: timings depend on the machine and its load; ratios measured in one run are what count.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import tempfile
import time
import tomllib
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")  # for the video row; the package itself sets it only when it renders

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from spacerobot_mj.controllers import DEFAULT_CONTROLLER, REGISTRY  # noqa: E402
from spacerobot_mj.core.loop import run  # noqa: E402
from spacerobot_mj.core.scenario import load_scenario, parse_scenario, resolve_path  # noqa: E402
from spacerobot_mj.model import TaskModel  # noqa: E402
from spacerobot_mj.output import RunSink, VideoRecorder  # noqa: E402
from spacerobot_mj.sim import load_model, truth_params  # noqa: E402
from spacerobot_mj.sim.plant import Plant  # noqa: E402

HERE = Path(__file__).resolve().parent
SCENARIO = "insertion_constant_friction"


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def cpu_s() -> float:
    """CPU time of this process, all its threads [s]."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    return me.ru_utime + me.ru_stime


def raw_go(steps: int):
    """One raw-physics pass: ``mj_step(m, d, steps)`` from the keyframe, zero torques, no contact."""
    model, _ = load_model()
    data = mujoco.MjData(model)

    def go():
        mujoco.mj_resetDataKeyframe(model, data, 0)
        mujoco.mj_step(model, data, steps)

    return go


def raw_physics(steps: int) -> float:
    return best(raw_go(steps), 3)


def in_loop_physics() -> float:
    """The run's own physics calls, timed (Plant.step wrapped): what MuJoCo costs inside the loop (contacts,
    clamp, solver)."""
    spent = [0.0]
    step = Plant.step

    def timed(self) -> None:
        t0 = time.perf_counter()
        step(self)
        spent[0] += time.perf_counter() - t0

    Plant.step = timed  # type: ignore[method-assign]
    try:
        run(load_scenario(SCENARIO))
    finally:
        Plant.step = step  # type: ignore[method-assign]
    return spent[0]


def scenario_at(control_dt_s: float):
    """5.1 with another control period (physics stays at 1 ms: mj_step n times per control update)."""
    raw = tomllib.loads(resolve_path(SCENARIO).read_text())
    raw["control"]["dt_s"] = control_dt_s
    return parse_scenario(raw, f"{SCENARIO} (control {control_dt_s * 1e3:g} ms)")


#: the raw-physics pass each run is paired with (set by main)
RAW = {"go": None}


def full_run(controller: str, mcap: bool, repeat: int, sc=None) -> tuple[float, float, float]:
    """(best wall time, its CPU time, median ratio to raw physics) of one 5.1 run, with or without its MCAP (written
    in the run's process). Each run is paired with a raw-physics pass timed just before it: this machine's
    speed drifts by +-25 % over minutes (a shared VM), so a ratio of two figures taken minutes apart is not one."""
    sc = sc or load_scenario(SCENARIO)
    best_wall, best_cpu, ratios = float("inf"), float("inf"), []
    for _ in range(repeat):
        t = time.perf_counter()
        RAW["go"]()
        raw = time.perf_counter() - t
        with tempfile.TemporaryDirectory() as tmp:
            c, t = cpu_s(), time.perf_counter()  # the sink's making counted too
            sinks = [RunSink(Path(tmp), sc, mcap=True)] if mcap else []
            r = run(sc, controller, sinks=sinks)
            wall, cpu = time.perf_counter() - t, cpu_s() - c
        assert r.status == "ok", r.message
        if wall < best_wall:
            best_wall, best_cpu = wall, cpu
        ratios.append(wall / raw)
    return best_wall, best_cpu, float(np.median(ratios))


def model_calls(n: int) -> tuple[float, float]:
    """(TaskModel.update, mj_fullM + Schur complement) per call [µs] on the same state."""
    model, ix = load_model(rigid_pads=True)
    data = mujoco.MjData(model)
    params = truth_params(model)
    tm = TaskModel(params.for_task(True, "plug_tip"))
    q = np.array([0.01, 0.4, 1.6, 1.1])
    qd = np.array([0.01, 0.2, -0.1, 0.3])
    data.qpos[ix.qpos_theta] = q
    data.qvel[ix.dof_theta] = qd
    mujoco.mj_forward(model, data)

    def analytic():
        for _ in range(n):
            tm.update(q, qd)  # X, J_Bt, J_Bt_dot, J_Bt^-1, M_theta, c_theta, M_X, c_X

    M = np.zeros((model.nv, model.nv))

    def mj():
        for _ in range(n):
            mujoco.mj_fullM(model, data, M)
            M11, M12 = M[:2, :2], M[:2, 2:]
            M[2:, 2:] - M12.T @ np.linalg.solve(M11, M12)

    return best(analytic, 5) / n * 1e6, best(mj, 5) / n * 1e6


SPATIAL_SCENARIO = "spatial_insertion_constant_friction"


def spatial_run_row(repeat: int) -> dict:
    """The spatial 5.1 run ([spatial]: within 6x) against the raw physics of its own model: ``mj_step(m, d, N)`` of
    the spatial insertion model (four pads, RK4 at 1 ms) from the scenario's initial state, zero torques, no contact,
    timed just before each run as :func:`full_run` pairs them: ``over_raw`` is the median of the paired ratios
    (benchmarks/spatial_run.py times the same two, best over best)."""
    from spacerobot_mj.core.spatial_run import run_spatial
    from spacerobot_mj.sim.spatial_plant import SpatialPlant

    sc = load_scenario(SPATIAL_SCENARIO)
    steps = round(sc.duration_s / sc.control_dt_s)
    plant = SpatialPlant(sc)
    run_spatial(sc)  # warm-up: the compiled kernels
    raws, runs = [], []
    for _ in range(repeat):
        t = time.perf_counter()
        plant.reset()
        mujoco.mj_step(plant.model, plant.data, steps)
        raws.append(time.perf_counter() - t)
        t = time.perf_counter()
        r = run_spatial(sc)
        runs.append(time.perf_counter() - t)
        assert r.status == "ok", r.message
    ratios = [b / a for a, b in zip(raws, runs)]
    return {"scenario": SPATIAL_SCENARIO, "steps": steps, "raw_physics_s": min(raws), "run_s": min(runs),
            "over_raw": float(np.median(ratios))}  # fmt: skip


def video_fps(frames: int, repeat: int = 3) -> float:
    """Render + encode frames per second at 640x480, best of ``repeat`` (llvmpipe and x264 share 2 cores)."""
    model, _ = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    mujoco.mj_forward(model, data)
    rates = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp, VideoRecorder(model, Path(tmp) / "v.mp4") as rec:
            rec.frame(data)
            t = time.perf_counter()
            for _ in range(frames):
                mujoco.mj_step(model, data, 33)
                rec.frame(data)
            rates.append(frames / (time.perf_counter() - t))
    return max(rates)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="only the default controller, fewer repeats")
    args = ap.parse_args()
    repeat = 3 if args.quick else 5
    load0 = os.getloadavg()[0]  # the machine's load: figures under load are slower and noisier
    sc = load_scenario(SCENARIO)
    steps = round(sc.duration_s / sc.physics_dt_s)
    run(sc)  # warm-up: loads the compiled kernels (compiles them on a fresh checkout)
    RAW["go"] = raw_go(steps)
    raw = raw_physics(steps)
    physics = in_loop_physics()
    per = {}
    for name in [DEFAULT_CONTROLLER] if args.quick else list(REGISTRY):
        no_w, no_c, no_r = full_run(name, False, repeat)
        mc_w, mc_c, mc_r = full_run(name, True, repeat)
        per[name] = {"no_mcap_s": no_w, "mcap_s": mc_w, "no_mcap_cpu_s": no_c, "mcap_cpu_s": mc_c,
                     "no_mcap_over_raw": no_r, "mcap_over_raw": mc_r}  # fmt: skip
    slow_w, slow_c, slow_r = full_run(DEFAULT_CONTROLLER, True, repeat, scenario_at(0.002))
    full = per[DEFAULT_CONTROLLER]["mcap_s"]
    a_us, m_us = model_calls(5000)
    res = {
        "scenario": SCENARIO,
        "steps": steps,
        "raw_physics_s": raw,
        "in_loop_physics_s": physics,
        "full_run_s": full,
        "full_run_cpu_s": per[DEFAULT_CONTROLLER]["mcap_cpu_s"],
        "full_over_raw": per[DEFAULT_CONTROLLER]["mcap_over_raw"],  # paired: see full_run
        "full_no_mcap_s": per[DEFAULT_CONTROLLER]["no_mcap_s"],
        "full_500hz_control_s": slow_w,
        "real_time_factor": sc.duration_s / full,
        "model_call_us": a_us,
        "mujoco_call_us": m_us,
        "model_over_mujoco": a_us / m_us,
        "video_fps": video_fps(150),
        "spatial": spatial_run_row(repeat),
        "per_controller": per,
        "cpu": os.cpu_count(),
        "mujoco": mujoco.__version__,
        "load_avg_1min": [load0, os.getloadavg()[0]],  # at the start and at the end
        "quick": args.quick,
    }
    (HERE / "results.json").write_text(json.dumps(res, indent=2) + "\n")
    nd = per[DEFAULT_CONTROLLER]["no_mcap_s"]
    sp = res["spatial"]
    lines = [
        f"Measured by `python benchmarks/run.py` ({SCENARIO}, {steps} steps of 1 ms, RK4, control at 1 kHz; "
        f"{os.cpu_count()} cores; 1-minute load average {load0:.1f} at the start, {res['load_avg_1min'][1]:.1f} at "
        f"the end{'; --quick' if args.quick else ''}). Best of {repeat} runs; the MCAP is written in the run's "
        "process. "
        "A ratio × raw is the median over the runs of each run's time over a raw-physics pass timed just before "
        "it: this VM's speed drifts by ±25 % over minutes.",
        "",
        "| what | figure | target |",
        "|---|---|---|",
        f"| raw physics: `mj_step(m, d, {steps})`, zero torques, no contact | {raw:.3f} s | the limit |",
        f"| MuJoCo's share of the full run: its physics calls, with contacts and the clamp | {physics:.3f} s "
        f"({physics / raw:.1f}× raw) | |",
        f"| full 5.1 run, {DEFAULT_CONTROLLER}, no MCAP | {nd:.3f} s "
        f"({per[DEFAULT_CONTROLLER]['no_mcap_over_raw']:.1f}× raw) | ≤ 3.6× raw |",
        f"| **full 5.1 run, {DEFAULT_CONTROLLER}, with MCAP** | **{full:.3f} s "
        f"({res['full_over_raw']:.1f}× raw)**, CPU {res['full_run_cpu_s']:.2f} s | ≤ 4.5× raw |",
        f"| real-time factor | {sc.duration_s / full:.1f} | ≥ 30 |",
        f"| full 5.1 run with MCAP, control at 500 Hz (physics 1 kHz, `mj_step` twice per update) | {slow_w:.3f} s "
        f"({slow_r:.1f}× raw), CPU {slow_c:.2f} s | |",
        f"| analytic model call (`TaskModel.update`: X, J_Bt, J̇_Bt, J_Bt⁻¹, M_θ, c_θ, M_X, c_X) | {a_us:.2f} µs "
        f"({a_us / m_us:.2f}× MuJoCo) | ≤ 2× MuJoCo |",
        f"| MuJoCo reference (`mj_fullM` + Schur complement, numpy) | {m_us:.2f} µs | |",
        f"| video render + encode, 640×480 | {res['video_fps']:.0f} frames/s | ≥ 100 |",
        f"| spatial 5.1 run (`spatial_nominal` on Pinocchio, no MCAP) against its own model's raw physics "
        f"({sp['raw_physics_s']:.3f} s) | {sp['run_s']:.3f} s ({sp['over_raw']:.1f}× raw) | ≤ 6× raw |",
        "",
        "| controller | run, no MCAP [s] | run, with MCAP [s] | ×raw with MCAP | CPU with MCAP [s] |",
        "|---|---|---|---|---|",
    ]
    lines += [
        f"| {k} | {v['no_mcap_s']:.3f} | {v['mcap_s']:.3f} | {v['mcap_over_raw']:.1f} | {v['mcap_cpu_s']:.2f} |"
        for k, v in per.items()
    ]
    (HERE / "results.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
