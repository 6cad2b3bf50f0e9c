"""Study throughput: runs/min on 1 and 2 local workers, a 1000-run study of 5.1, resume after a kill, and a
study on an external cluster with a worker killed mid-study; the per-run cost against raw physics. Writes
benchmarks/study_results.json.

    python benchmarks/study_bench.py                 # everything (about 15 min on 2 cores)
    python benchmarks/study_bench.py --runs 1000 --scaling-runs 60
    python benchmarks/study_bench.py --cost-only --repeat 3   # the per-run cost alone (2 workers), 3 times

The study is studies/robustness_5_1.toml (5.1, the default controller, belief errors dispersed) with its
``runs`` replaced. Figures: ``wall_s`` is the whole study as the CLI runs it (cluster start, warm-up, runs,
results.parquet, summary, plots); ``runs_per_min`` counts rows over that wall time; ``steady_runs_per_min``
counts them between the first and the last row written (the cluster's throughput once started).
The per-run cost is the worker-seconds a row costs, workers x wall_s / rows (start-up and summary included;
``steady``: between the first and the last row), over a raw-physics pass (``mj_step(m, d, 15000)`` from the
keyframe, zero torques, no contact: benchmarks/run.py's reference, best of 3) timed just before the study.
Timings depend on the machine and its load: only figures measured back to back compare.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}  # the child imports spacerobot_mj: MUJOCO_GL is set
STUDY = ROOT / "studies" / "robustness_5_1.toml"
VOLATILE = ("wall_time_s", "worker")
RAW_STEPS = 15000  # the raw-physics pass: a 15 s run's physics steps at 1 ms (benchmarks/run.py)


def study_file(d: Path, runs: int) -> Path:
    from spacerobot_mj.core.tomlw import dumps

    raw = tomllib.loads(STUDY.read_text())
    raw["runs"] = runs
    d.mkdir(parents=True, exist_ok=True)
    p = d / f"bench_{runs}.toml"
    p.write_text(dumps(raw))
    return p


def cli(*args) -> list[str]:
    return [sys.executable, "-m", "spacerobot_mj.cli", "study", *map(str, args)]


def rows(out: Path) -> dict:
    from spacerobot_mj.study.store import RowStore

    return {r["run_id"]: {k: v for k, v in r.items() if k not in VOLATILE} for r in RowStore(out).rows()}


def steady(out: Path) -> float | None:
    t = sorted(p.stat().st_mtime for p in (out / "rows").glob("*.json"))
    return (len(t) - 1) / (t[-1] - t[0]) * 60 if len(t) > 2 and t[-1] > t[0] else None


def timed_study(path: Path, out: Path, *extra) -> dict:
    shutil.rmtree(out, ignore_errors=True)
    c0 = _children_cpu()
    t0 = time.perf_counter()
    r = subprocess.run(cli(path, "--out", out, *extra), capture_output=True, text=True, env=ENV)
    wall = time.perf_counter() - t0
    cpu = _children_cpu() - c0
    if r.returncode != 0:
        raise RuntimeError(f"study failed ({r.returncode}): {r.stderr[-2000:]}")
    n = len(list((out / "rows").glob("*.json")))
    task = [r["wall_time_s"] for r in _stored(out)]
    return {"rows": n, "wall_s": wall, "runs_per_min": n / wall * 60, "steady_runs_per_min": steady(out),
            "cpu_s": cpu, "cpu_s_per_run": cpu / n, "task_s_per_run": sum(task) / len(task),
            # what 2 dedicated cores would give at this CPU cost per run (start-up and summary included)
            "cpu_bound_runs_per_min_2_cores": 2 * 60 / (cpu / n)}  # fmt: skip


def _stored(out: Path) -> list[dict]:
    from spacerobot_mj.study.store import RowStore

    return RowStore(out).rows()


def raw_physics_s(steps: int = RAW_STEPS) -> float:
    """Best of 3 raw-physics passes [s]: ``mj_step(m, d, steps)`` from the keyframe, zero torques, no contact."""
    import mujoco

    from spacerobot_mj.sim import load_model

    model, _ = load_model()
    data = mujoco.MjData(model)
    times = []
    for _ in range(3):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, steps)
        times.append(time.perf_counter() - t0)
    return min(times)


def per_run_cost(path: Path, out: Path, workers: int) -> dict:
    """A study on ``workers`` local workers, paired with a raw-physics pass timed just before it: worker-seconds per
    row (whole command and steady) and the in-task time per row, each over raw physics."""
    raw = raw_physics_s()
    r = timed_study(path, out, "--workers", str(workers))
    worker_s = workers * r["wall_s"] / r["rows"]
    steady_s = workers * 60.0 / r["steady_runs_per_min"] if r["steady_runs_per_min"] else None
    return {**r, "workers": workers, "raw_physics_s": raw, "worker_s_per_run": worker_s,
            "worker_s_per_run_over_raw": worker_s / raw, "steady_worker_s_per_run": steady_s,
            "steady_over_raw": steady_s / raw if steady_s else None,
            "task_over_raw": r["task_s_per_run"] / raw}  # fmt: skip


def _children_cpu() -> float:
    """CPU time [s] of finished, waited-for child processes and their descendants (the study's workers)."""
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def resume_after_kill(path: Path, out: Path, full_wall: float, n: int) -> dict:
    """SIGINT (to the process group) once half the rows are stored, then --resume; against the full time."""
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    p = subprocess.Popen(cli(path, "--out", out), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                         env=ENV, start_new_session=True)  # fmt: skip
    while len(list((out / "rows").glob("*.json"))) < n // 2 and p.poll() is None:
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGINT)
    p.communicate()
    killed_at = time.perf_counter() - t0
    kept = len(list((out / "rows").glob("*.json")))
    t1 = time.perf_counter()
    r = subprocess.run(cli(path, "--out", out, "--resume"), capture_output=True, text=True, env=ENV)
    resume = time.perf_counter() - t1
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-2000:])
    return {"exit_on_ctrl_c": p.returncode, "killed_after_s": killed_at, "rows_kept": kept, "resume_s": resume,
            "full_s": full_wall, "resume_over_full": resume / full_wall}  # fmt: skip


def external_killed_worker(path: Path, out: Path) -> dict:
    """dask scheduler + dask worker --nworkers 2 on 127.0.0.1; one worker process SIGKILLed mid-study."""
    from distributed import Client

    shutil.rmtree(out, ignore_errors=True)
    start = dict(stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV)
    sched = subprocess.Popen(["dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                              "--dashboard-address", "127.0.0.1:0"], **start)  # fmt: skip
    procs = [sched]
    try:
        addr = None
        while addr is None:
            line = sched.stdout.readline()
            if "Scheduler at:" in line:
                addr = line.split("Scheduler at:")[1].strip()
        procs.append(subprocess.Popen(["dask", "worker", addr, "--nworkers", "2", "--nthreads", "1", "--host",
                                       "127.0.0.1", "--no-dashboard"], **start))  # fmt: skip
        c = Client(addr)
        c.wait_for_workers(2)
        victim = next(iter(c.run(os.getpid).values()))
        t0 = time.perf_counter()
        study = subprocess.Popen(cli(path, "--out", out, "--scheduler", addr), stdout=subprocess.DEVNULL,
                                 stderr=subprocess.PIPE, text=True, env=ENV)  # fmt: skip
        n_total = tomllib.loads(path.read_text())["runs"]
        while len(list((out / "rows").glob("*.json"))) < n_total // 3 and study.poll() is None:
            time.sleep(0.05)
        done_at_kill = len(list((out / "rows").glob("*.json")))
        os.kill(victim, signal.SIGKILL)
        _, err = study.communicate()
        wall = time.perf_counter() - t0
        c.close()
        ids = sorted(rows(out))
        return {"exit": study.returncode, "rows": len(ids), "unique": len(set(ids)), "rows_at_kill": done_at_kill,
                "wall_s": wall, "every_row_once": ids == list(range(n_total))}  # fmt: skip
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)


def save(res: dict, path: str) -> None:
    """Written after every step, so an interrupted benchmark keeps what it measured."""
    res["machine"]["load_avg_at_end"] = os.getloadavg()
    Path(path).write_text(json.dumps(res, indent=2) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000, help="runs of the full study")
    ap.add_argument("--scaling-runs", type=int, default=60, help="runs of the 1- and 2-worker studies")
    ap.add_argument("--skip-full", action="store_true")
    ap.add_argument("--cost-only", action="store_true", help="only the per-run cost (2 workers, --scaling-runs runs)")
    ap.add_argument("--repeat", type=int, default=1, help="--cost-only: measurements, each paired with raw physics")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "study_results.json"))
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="study_bench_"))
    res: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                             "load_avg_at_start": os.getloadavg()}, "study": str(STUDY.relative_to(ROOT))}  # fmt: skip
    small = study_file(tmp, a.scaling_runs)
    if a.cost_only:
        res["per_run_cost"] = []
        for i in range(a.repeat):
            print(f"per-run cost {i + 1}/{a.repeat}: {a.scaling_runs} runs on 2 workers", flush=True)
            res["per_run_cost"].append(per_run_cost(small, tmp / "cost", 2))
            print(json.dumps(res["per_run_cost"][-1], indent=1), flush=True)
            save(res, a.out)
        shutil.rmtree(tmp, ignore_errors=True)
        return
    print(f"scaling: {a.scaling_runs} runs on 1 and on 2 workers", flush=True)
    res["one_worker"] = timed_study(small, tmp / "w1", "--workers", "1")
    res["two_workers"] = per_run_cost(small, tmp / "w2", 2)
    res["speedup_2_over_1"] = res["two_workers"]["runs_per_min"] / res["one_worker"]["runs_per_min"]
    s1, s2 = res["one_worker"]["steady_runs_per_min"], res["two_workers"]["steady_runs_per_min"]
    res["steady_speedup_2_over_1"] = s2 / s1 if s1 and s2 else None
    res["same_rows_1_and_2_workers"] = rows(tmp / "w1") == rows(tmp / "w2")
    print(json.dumps(res, indent=1), flush=True)
    save(res, a.out)
    print("resume after Ctrl-C at half", flush=True)
    res["resume"] = resume_after_kill(small, tmp / "resume", res["two_workers"]["wall_s"], a.scaling_runs)
    res["resume"]["same_rows"] = rows(tmp / "resume") == rows(tmp / "w2")
    print(json.dumps(res["resume"], indent=1), flush=True)
    save(res, a.out)
    print("external cluster, one worker killed", flush=True)
    res["external_killed_worker"] = external_killed_worker(small, tmp / "ext")
    res["external_killed_worker"]["same_rows_as_local"] = rows(tmp / "ext") == rows(tmp / "w2")
    print(json.dumps(res["external_killed_worker"], indent=1), flush=True)
    save(res, a.out)
    if not a.skip_full:
        print(f"full: {a.runs} runs on the default cluster", flush=True)
        res["full"] = timed_study(study_file(tmp, a.runs), tmp / "full")
        res["full"]["runs"] = a.runs
        res["full"]["target_s"] = 600.0
        res["full"]["met"] = res["full"]["wall_s"] <= 600.0
        print(json.dumps(res["full"], indent=1), flush=True)
    save(res, a.out)
    print(f"wrote {a.out}")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
