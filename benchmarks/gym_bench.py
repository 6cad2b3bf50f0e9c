"""Speed of spacerobot_mj.gym against the CLI loop, measured side by side in one process.

    python benchmarks/gym_bench.py [--quick] [--json out.json]

- env steps per second, per action mode, over whole 5.1 episodes (zero action: residual and impedance are then the
  CLI run; torque mode with zero torque runs to the end too), against the CLI loop's control steps per second;
- a zero-residual episode's time over the CLI run's (wall and CPU; the acceptance bar: <= 2x);
- reset time (a new run: model compile, controller, reference, provenance);
- async vector env scaling: control steps per second of make_vec(..., vectorization_mode="async") with 1 and 2
  envs against one env stepped in this process, with action_repeat 1 (an env step per control step) and 10.

Not a test: timings depend on the machine and its load; only ratios measured in one run count. Best of
``--repeat`` (3) interleaved rounds.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium
import numpy as np

import spacerobot_mj as sr  # sets MUJOCO_GL=egl before mujoco is imported (gymnasium does not import it)
import spacerobot_mj.gym  # noqa: F401  (registers the ids)

ENV_ID, SCENARIO = "spacerobot_mj/Insertion-v0", "insertion_constant_friction"


def timed(fn) -> tuple[float, float]:
    """(wall [s], CPU of this process [s]) of one call."""
    w, c = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w, time.process_time() - c


def best(fn, repeat: int) -> tuple[float, float]:
    runs = [timed(fn) for _ in range(repeat)]
    return min(r[0] for r in runs), min(r[1] for r in runs)  # wall and CPU minima, each over the runs


def episode(env, action: np.ndarray) -> int:
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        *_, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            return steps


def vector_rate(num_envs: int, steps: int, repeat: int = 1) -> float:
    """Control steps per second (all envs) of an async vector env, zero residual, after its reset."""
    venv = gymnasium.make_vec(ENV_ID, num_envs=num_envs, vectorization_mode="async", action_repeat=repeat)
    try:
        venv.reset(seed=0)
        a = np.zeros((num_envs, 4))
        t = time.perf_counter()
        for _ in range(steps // repeat):
            venv.step(a)
        return num_envs * (steps // repeat) * repeat / (time.perf_counter() - t)
    finally:
        venv.close()


def single_rate(steps: int, repeat: int = 1) -> float:
    """Control steps per second of one env stepped in this process."""
    env = gymnasium.make(ENV_ID, action_repeat=repeat).unwrapped
    env.reset(seed=0)
    a = np.zeros(4)
    t = time.perf_counter()
    for _ in range(steps // repeat):
        env.step(a)
    return (steps // repeat) * repeat / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat, shorter vector runs")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args()
    repeat = 1 if args.quick else args.repeat
    vec_steps = 1000 if args.quick else 3000

    sc = sr.load_scenario(SCENARIO)
    n = round(sc.duration_s / sc.control_dt_s) + 1
    sr.run(sc)  # warm: numba cache, imports
    out: dict = {"scenario": SCENARIO, "control_steps": n, "repeat": repeat}
    # Interleaved, one of each per round, so that the machine's load falls on all alike; best of the rounds.
    envs = {m: gymnasium.make(ENV_ID, action_mode=m).unwrapped for m in ("residual", "impedance", "torque")}
    zero = {m: np.zeros(e.action_space.shape) for m, e in envs.items()}
    steps = {m: episode(e, zero[m]) for m, e in envs.items()}  # warm, and the episode length
    runs: dict[str, list[tuple[float, float]]] = {"cli": [], **{m: [] for m in envs}}
    for _ in range(repeat):
        runs["cli"].append(timed(lambda: sr.run(sc)))
        for m, e in envs.items():
            runs[m].append(timed(lambda e=e, a=zero[m]: episode(e, a)))
    cli_wall, cli_cpu = (min(r[i] for r in runs["cli"]) for i in (0, 1))
    out["cli"] = {"wall_s": cli_wall, "cpu_s": cli_cpu, "steps_per_s": n / cli_wall}
    out["modes"] = {}
    for mode in envs:
        wall, cpu = (min(r[i] for r in runs[mode]) for i in (0, 1))
        paired = sorted(w / c[0] for (w, _), c in zip(runs[mode], runs["cli"]))
        out["modes"][mode] = {
            "steps": steps[mode],
            "wall_s": wall,
            "cpu_s": cpu,
            "steps_per_s": steps[mode] / wall,
            "over_cli_wall": wall / cli_wall,
            "over_cli_cpu": cpu / cli_cpu,
            "over_cli_wall_paired_median": paired[len(paired) // 2],
        }
    env = gymnasium.make(ENV_ID).unwrapped
    out["reset_s"] = best(lambda: env.reset(seed=0), max(repeat, 3))[0]
    out["vector"] = {"control_steps": vec_steps, "cpus": os.cpu_count(), "load_average_1min": os.getloadavg()[0]}
    for repeat_ in (1, 10):
        r1 = single_rate(vec_steps, repeat_)
        v1, v2 = vector_rate(1, vec_steps, repeat_), vector_rate(2, vec_steps, repeat_)
        out["vector"][f"action_repeat_{repeat_}"] = {
            "single_in_process_steps_per_s": r1, "async_1_steps_per_s": v1, "async_2_steps_per_s": v2,
            "async_2_over_async_1": v2 / v1, "async_2_over_single": v2 / r1,
        }  # fmt: skip

    print(f"CLI run: {cli_wall:.2f} s wall, {cli_cpu:.2f} s CPU, {n / cli_wall:.0f} control steps/s")
    for mode, m in out["modes"].items():
        print(f"env {mode:9s}: {m['steps_per_s']:6.0f} steps/s; episode {m['wall_s']:.2f} s = "
              f"{m['over_cli_wall']:.2f}x the CLI run (CPU {m['over_cli_cpu']:.2f}x; "
              f"paired median {m['over_cli_wall_paired_median']:.2f}x)")  # fmt: skip
    print(f"reset: {out['reset_s'] * 1e3:.0f} ms")
    v = out["vector"]
    for key, f in v.items():
        if key.startswith("action_repeat"):
            print(f"vector, {key}: single {f['single_in_process_steps_per_s']:.0f}, async 1 env "
                  f"{f['async_1_steps_per_s']:.0f}, async 2 envs {f['async_2_steps_per_s']:.0f} control steps/s "
                  f"({f['async_2_over_async_1']:.2f}x async 1, {f['async_2_over_single']:.2f}x single)")  # fmt: skip
    print(f"on {v['cpus']} cores, load average {v['load_average_1min']:.1f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)


if __name__ == "__main__":
    main()
