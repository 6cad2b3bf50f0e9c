"""The first run of a process, with and without MCAP: what a single CLI run pays that benchmarks/run.py's median
of repeated runs does not show (the writer child is forked then, and the copy-on-write faults fall on that run).

    python benchmarks/first_run.py [--runs N]

Each sample is a fresh Python process that loads the scenario and times one ``spacerobot_mj.run`` of 5.1 (the
compiled kernels are loaded from numba's cache during it, as in the CLI), with a RunSink writing run.mcap or
without; the two kinds alternate so that the machine's drift falls on both. Prints the medians, their difference
and the minor page faults of the run (ru_minflt). Not part of the test suite.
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=11, help="fresh processes of each kind (default 11)")
    args = ap.parse_args()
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
