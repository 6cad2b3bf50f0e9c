"""The spatial 5.1 run against the raw physics of its own model, side by side in one process ([spatial]: within 6x).

    python benchmarks/spatial_run.py [--repeats 3] [--json benchmarks/spatial_run.json]

Raw physics: ``mj_step(m, d, N)`` of the spatial insertion model (the run's own MjModel: the scene with the four
pads, RK4 at 1 ms) from the scenario's initial state, zero torques, N = the run's steps. The run: ``run_spatial`` of
``spatial_insertion_constant_friction`` with its default controller (Pinocchio model, recording, metrics). Best of
``--repeats`` each; on a shared machine the ratio measured in one process is what counts.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import mujoco
from run import best  # benchmarks/run.py, beside this file (its folder is sys.path[0])

from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.core.spatial_run import run_spatial
from spacerobot_mj.sim.spatial_plant import SpatialPlant

SCENARIO = "spatial_insertion_constant_friction"


def main() -> None:
    ap = argparse.ArgumentParser(prog="python benchmarks/spatial_run.py")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    sc = load_scenario(SCENARIO)
    steps = round(sc.duration_s / sc.control_dt_s)
    plant = SpatialPlant(sc)
    m, d = plant.model, plant.data

    def raw() -> None:
        plant.reset()
        mujoco.mj_step(m, d, steps)

    t_raw = best(raw, a.repeats)
    t_run = best(lambda: run_spatial(sc), a.repeats)
    res = {"scenario": SCENARIO, "steps": steps, "raw_physics_s": t_raw, "run_s": t_run, "ratio": t_run / t_raw,
           "bar": 6.0, "load_1min": os.getloadavg()[0]}  # fmt: skip
    print(f"{SCENARIO}: {steps} steps; raw physics {t_raw:.2f} s, the run {t_run:.2f} s: {t_run / t_raw:.1f}x "
          f"(bar 6x; load {res['load_1min']:.1f})")  # fmt: skip
    if a.json:
        a.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
