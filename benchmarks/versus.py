"""This checkout's 5.1 run against another checkout's, in alternating processes, paired with raw physics.

    git worktree add /tmp/old 954ca7c          # or any checkout of another revision
    python benchmarks/versus.py /tmp/old [--rounds 3] [--runs 5]

Each round starts one process per checkout (``PYTHONPATH`` set to it, its own kernel cache), which warms up with one
run, then times ``--runs`` times: ``mj_step(m, d, 15000)`` from the keyframe (the raw physics), then the default
controller's 5.1 run without output (``spacerobot_mj.run(load_scenario("insertion_constant_friction"))``). It prints
per process the best run, the best raw pass and the median of run / raw. Alternating the checkouts round by round
puts both in the same minutes of a machine whose speed drifts; only figures of one invocation compare.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import sys, time
import mujoco
import spacerobot_mj as sr
try:
    from spacerobot_mj.sim.mjcf import load_model
except ImportError:  # before the package layout of [solid]
    from spacerobot_mj.mjcf import load_model
sc = sr.load_scenario("insertion_constant_friction")
r = sr.run(sc)
m, _ = load_model()
d = mujoco.MjData(m)
ratios, runs, raws = [], [], []
for _ in range(int(sys.argv[1])):
    mujoco.mj_resetDataKeyframe(m, d, 0)
    t = time.perf_counter(); mujoco.mj_step(m, d, 15000); raw = time.perf_counter() - t
    t = time.perf_counter(); r = sr.run(sc); run = time.perf_counter() - t
    ratios.append(run / raw); runs.append(run); raws.append(raw)
ratios.sort()
print(f"run {min(runs):.3f} s, raw {min(raws):.3f} s, median run/raw {ratios[len(ratios) // 2]:.2f}, "
      f"success {r.metrics['success']}")
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("other", type=Path, help="the other checkout")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=5, help="timed runs per process")
    a = ap.parse_args()
    trees = {"other": a.other.resolve(), "this": ROOT}
    with tempfile.TemporaryDirectory() as cache:
        for k in range(a.rounds):
            for name, tree in trees.items():
                env = {**os.environ, "PYTHONPATH": str(tree), "SPACEROBOT_MJ_CACHE": f"{cache}/{name}"}
                r = subprocess.run([sys.executable, "-c", CHILD, str(a.runs)], env=env, cwd=tempfile.gettempdir(),
                                   capture_output=True, text=True)  # fmt: skip
                line = r.stdout.strip().splitlines()[-1] if r.returncode == 0 else f"failed: {r.stderr.strip()[-300:]}"
                print(f"round {k + 1} {name} ({tree}): {line}", flush=True)
    print(f"load average now {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
