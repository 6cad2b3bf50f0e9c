"""The whole `run` command against the simulation it reports: how much a user waits beyond the run itself.

    python benchmarks/command_bench.py               # 5 timed runs of 5.1 after a warm-up
    python benchmarks/command_bench.py --runs 9 --scenario insertion_friction_jump

Each timed run is ``python -m spacerobot_mj.cli run SCENARIO --out TMP --force`` as a child process (imports,
the run writing its MCAP in its own process, metrics.json, trajectory.npz, the plots and the process's exit), timed
from start to exit; ``wall_time_s`` of its metrics.json is the simulation the command prints. Figures: the
median and range of the command's wall time, of the simulation's, of their ratio (the bar: <= 2.0) and of
the overhead (command - simulation). Writes benchmarks/command_results.json. The warm-up run also compiles the
controller's kernels if this checkout has not yet. Timings depend on the machine and its load: only figures
measured back to back compare.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RATIO_BAR = 2.0  # the warm command <= 2.0 x its simulation ([solid], keep)


def one_run(scenario: str, out: Path) -> tuple[float, float]:
    """(command wall [s], simulation wall [s]) of one `run`."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    argv = [sys.executable, "-m", "spacerobot_mj.cli", "run", scenario, "--out", str(out), "--force"]
    t0 = time.perf_counter()
    r = subprocess.run(argv, capture_output=True, text=True, env=env, cwd=ROOT)
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"run exited {r.returncode}:\n{r.stderr}")
    return wall, float(json.loads((out / "metrics.json").read_text())["wall_time_s"])


def spread(xs: list[float]) -> dict:
    return {"median": statistics.median(xs), "min": min(xs), "max": max(xs)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="insertion_constant_friction")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "command_results.json"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        one_run(args.scenario, out)  # warm-up: kernels compiled, files cached
        rows = [one_run(args.scenario, out) for _ in range(args.runs)]
    command, sim = [w for w, _ in rows], [s for _, s in rows]
    ratio = [w / s for w, s in rows]
    result = {
        "scenario": args.scenario,
        "runs": args.runs,
        "command_s": spread(command),
        "simulation_s": spread(sim),
        "ratio": spread(ratio),
        "overhead_s": spread([w - s for w, s in rows]),
        "bar_ratio": RATIO_BAR,
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "load_avg": os.getloadavg()},
    }
    Path(args.out).write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    r, o, load = result["ratio"], result["overhead_s"], result["machine"]["load_avg"][0]
    print(f"{args.scenario}: command {result['command_s']['median']:.2f} s, simulation "
          f"{result['simulation_s']['median']:.2f} s; ratio {r['median']:.2f} ({r['min']:.2f}-{r['max']:.2f}), "
          f"overhead {o['median']:.2f} s ({o['min']:.2f}-{o['max']:.2f}); load {load:.1f}")  # fmt: skip


if __name__ == "__main__":
    main()
