"""Where a spatial control step's time goes: the parts of the spatial 5.1 run, each timed inside the run.

    python benchmarks/spatial_step_parts.py [--json FILE]

Runs ``spatial_insertion_constant_friction`` with its default controller (``spatial_nominal``) once to warm up, then
once more with the parts wrapped in timers (``perf_counter`` around each call: ~0.7 µs a call, ~0.2 µs of it inside
the figures), and prints µs per control step for each part, beside the raw physics of the run's own model
(``mj_step(m, d, N)`` from the initial state, zero torques, no contact; the mean of a pass just before the run and
one just after) over the same N, and the plant's step split by whether it ends in contact. Nested parts (the model
update inside the controller, the fixture inside actuate, the observation inside sensing) are also counted in their
parent. The figures of docs/spatial_model.md, "Speed". Not part of the test suite.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import mujoco

from spacerobot_mj.controllers.spatial import SpatialImpedance
from spacerobot_mj.core import spatial_run
from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.model.spatial import SpatialModel
from spacerobot_mj.sim.spatial_friction import SpatialFrictionFixture
from spacerobot_mj.sim.spatial_plant import SpatialPlant
from spacerobot_mj.sim.spatial_recorder import SpatialRecorder

SCENARIO = "spatial_insertion_constant_friction"
PLANT_STEP = "plant step (mj_step + mj_forward, checks)"
PARTS = {  # label: (class, method)
    PLANT_STEP: (SpatialPlant, "step"),
    "controller (compute)": (SpatialImpedance, "compute"),
    "  of which its model's update_task": (SpatialModel, "update_task"),
    "actuate (clip, fixture, force limit)": (SpatialPlant, "actuate"),
    "  of which the fixture": (SpatialFrictionFixture, "update"),
    "testbed's X_c inputs (compliance_inputs)": (SpatialRecorder, "compliance_inputs"),
    "testbed's X_c (admittance step)": (spatial_run._Compliance, "step"),
    "sensing and the reference row (_sense)": (spatial_run.SpatialEpisode, "_sense"),
    "  of which observe": (SpatialPlant, "observe"),
    "recorder (record)": (SpatialRecorder, "record"),
}


def timed_run(sc) -> tuple[float, dict[str, float], dict[str, float]]:
    """The run's wall time, the seconds spent in each part, and the plant step's seconds and count split by whether
    the step ends in contact (``ncon > 0``: the pads on the plug)."""
    spent = dict.fromkeys(PARTS, 0.0)
    split = {"free_s": 0.0, "free_steps": 0, "contact_s": 0.0, "contact_steps": 0}
    saved = []
    for label, (cls, name) in PARTS.items():
        fn = getattr(cls, name)
        saved.append((cls, name, fn))

        def wrap(*a, _fn=fn, _label=label, **kw):
            t0 = time.perf_counter()
            try:
                return _fn(*a, **kw)
            finally:
                dt = time.perf_counter() - t0
                spent[_label] += dt
                if _label == PLANT_STEP:  # a[0] is the plant
                    key = "contact" if a[0].data.ncon else "free"
                    split[key + "_s"] += dt
                    split[key + "_steps"] += 1

        setattr(cls, name, wrap)
    try:
        t = time.perf_counter()
        r = spatial_run.run_spatial(sc)
        wall = time.perf_counter() - t
    finally:
        for cls, name, fn in saved:
            setattr(cls, name, fn)
    assert r.status == "ok", r.message
    return wall, spent, split


def main() -> None:
    ap = argparse.ArgumentParser(prog="python benchmarks/spatial_step_parts.py")
    ap.add_argument("--json", type=Path)
    a = ap.parse_args()
    sc = load_scenario(SCENARIO)
    steps = round(sc.duration_s / sc.control_dt_s)
    spatial_run.run_spatial(sc)  # warm-up: the compiled kernels
    plant = SpatialPlant(sc)

    def raw_pass() -> float:
        plant.reset()
        t = time.perf_counter()
        mujoco.mj_step(plant.model, plant.data, steps)
        return time.perf_counter() - t

    before = raw_pass()
    wall, spent, split = timed_run(sc)
    raw = (before + raw_pass()) / 2  # the machine's speed drifts: the mean of a pass before and one after
    us = {k: v / steps * 1e6 for k, v in spent.items()}
    res = {"scenario": SCENARIO, "steps": steps, "raw_step_us": raw / steps * 1e6, "run_step_us": wall / steps * 1e6,
           "parts_us": us, "plant_step_free_us": split["free_s"] / max(split["free_steps"], 1) * 1e6,
           "plant_step_contact_us": split["contact_s"] / max(split["contact_steps"], 1) * 1e6,
           "contact_steps": split["contact_steps"], "load_1min": os.getloadavg()[0]}  # fmt: skip
    print(f"{SCENARIO}: {steps} steps, load {res['load_1min']:.1f}; µs per control step")
    print(f"  raw physics (mj_step, no contact)            {res['raw_step_us']:7.1f}")
    print(f"  the whole run (timed)                        {res['run_step_us']:7.1f}")
    for k, v in us.items():
        print(f"  {k:<45}{v:7.1f}")
    print(
        f"  plant step in free space / in contact ({res['contact_steps']} steps) "
        f"{res['plant_step_free_us']:.1f} / {res['plant_step_contact_us']:.1f}"
    )
    if a.json:
        a.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
