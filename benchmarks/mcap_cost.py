"""What MCAP costs a 5.1 run, paired against the same run without it, in the two situations a run can be in:

- the first run of a process (a single CLI run): its writer is a fork of the run's process, which then takes the
  copy-on-write faults. Each sample is a fresh Python process that times one ``spacerobot_mj.run`` (the compiled
  kernels are loaded from numba's cache during it, as in the CLI), with a RunSink or without, the two kinds
  alternating so that the machine's drift falls on both;
- a later run of a process that has written logs before (a study, a script's loop, benchmarks/run.py): the spare
  writer writes it (runlog/process.py). In one process, once the spare is ready, runs without and with MCAP
  alternate.

    python benchmarks/mcap_cost.py [--runs N]

Prints the medians of the paired differences (the sink's construction included) and the runs' minor page faults
(ru_minflt). Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

import numpy as np

ONE_RUN = r"""
import json, resource, sys, tempfile, time
from pathlib import Path
import spacerobot_mj as sr
from spacerobot_mj.runlog import RunSink
sc = sr.load_scenario("insertion_constant_friction")
with tempfile.TemporaryDirectory() as tmp:
    f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    t = time.perf_counter()
    sinks = [RunSink(Path(tmp), sc)] if sys.argv[1] == "mcap" else []
    r = sr.run(sc, sinks=sinks)
    wall = time.perf_counter() - t
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
assert r.status == "ok", r.message
print(json.dumps({"wall_s": wall, "minor_faults": faults}))
"""


def sample(kind: str) -> dict:
    out = subprocess.run([sys.executable, "-c", ONE_RUN, kind], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


LATER_RUNS = r"""
import json, resource, sys, tempfile, time
from pathlib import Path
import spacerobot_mj as sr
from spacerobot_mj.runlog import RunSink, process
sc = sr.load_scenario("insertion_constant_friction")
sr.run(sc)
for _ in range(2):  # earlier logs: the second starts the spare writer
    with tempfile.TemporaryDirectory() as tmp:
        sr.run(sc, sinks=[RunSink(Path(tmp), sc)])
deadline = time.monotonic() + 60
while not (process._SPARE is not None and process._SPARE.ready()):
    assert time.monotonic() < deadline, "the spare writer never became ready"
    time.sleep(0.05)
pairs = []
for _ in range(int(sys.argv[1])):
    t = time.perf_counter(); sr.run(sc); none = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        f0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        t = time.perf_counter(); sink = RunSink(Path(tmp), sc); sr.run(sc, sinks=[sink]); mcap = time.perf_counter() - t
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f0
    pairs.append({"none": none, "mcap": mcap, "faults": faults, "spare": sink._child._spare is not None})
print(json.dumps(pairs))
"""


def later_runs(n: int) -> None:
    out = subprocess.run([sys.executable, "-c", LATER_RUNS, str(n)], capture_output=True, text=True, check=True)
    pairs = json.loads(out.stdout.strip().splitlines()[-1])
    diff = [p["mcap"] - p["none"] for p in pairs]
    none, mcap = (float(np.median([p[k] for p in pairs])) for k in ("none", "mcap"))
    faults = int(np.median([p["faults"] for p in pairs]))
    print(f"later runs ({sum(p['spare'] for p in pairs)} of {len(pairs)} by the spare writer): "
          f"median {none:.3f} s without, {mcap:.3f} s with, minor faults {faults}")  # fmt: skip
    print(f"MCAP costs a later run {np.median(diff) * 1e3:.0f} ms (median of pairs; "
          f"{min(diff) * 1e3:.0f} to {max(diff) * 1e3:.0f} ms)")  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=11, help="fresh processes of each kind, and pairs of later runs (11)")
    args = ap.parse_args()
    later_runs(args.runs)
    got: dict[str, list[dict]] = {"none": [], "mcap": []}
    for _ in range(args.runs):
        for kind in got:
            got[kind].append(sample(kind))
    med = {k: float(np.median([s["wall_s"] for s in v])) for k, v in got.items()}
    faults = {k: int(np.median([s["minor_faults"] for s in v])) for k, v in got.items()}
    for kind in got:
        print(f"first run, {kind:4s}: median {med[kind]:.3f} s, minor faults {faults[kind]}")
    diff = [m["wall_s"] - n["wall_s"] for m, n in zip(got["mcap"], got["none"], strict=True)]
    print(f"MCAP costs the first run {np.median(diff) * 1e3:.0f} ms (median of pairs; "
          f"{min(diff) * 1e3:.0f} to {max(diff) * 1e3:.0f} ms)")  # fmt: skip


if __name__ == "__main__":
    main()
