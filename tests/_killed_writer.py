"""Child process for test_runlog: writes a run and dies part-way.

usage: python _killed_writer.py OUT.mcap MODE N
MODE raise: raise RuntimeError after N /state messages; MODE wait: print "ready" after N messages and keep
writing flat out (so the signal lands inside a record write as often as not) until the parent sends SIGTERM,
SIGINT or SIGKILL. MODE unguarded: like wait, but with RunLogger(handle_signals=False) (for experiments).
"""

import sys
import time

import mujoco
import numpy as np

from spacerobot_mj.output.mcap_log import DEFAULT_T0_NS, RunLogger
from spacerobot_mj.output.state_message import STATE_FIELDS
from spacerobot_mj.sim.mjcf import load_model


def values(k: int) -> dict:
    out = {}
    for f in STATE_FIELDS:
        out[f.name] = {"double": float(k), "int": k, "string": "s", "pose4": np.full(4, k), "repeated": np.full(4, k)}[
            f.kind
        ]
    return out


def main(path: str, mode: str, n: int) -> None:
    model, _ = load_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    dt_ns = 1_000_000
    with RunLogger(path, model=model, metadata={"mode": mode}, handle_signals=mode != "unguarded") as log:
        k = 0
        while True:
            t_ns = DEFAULT_T0_NS + k * dt_ns
            log.write_state(t_ns, values(k))
            if k % 10 == 0:
                mujoco.mj_step(model, data)
                log.write_tf(t_ns, data)
            if k % 250 == 249:  # as the run sink does once per block
                log.flush()
            k += 1
            if k == n:
                if mode == "raise":
                    raise RuntimeError(f"controller diverged after {n} steps")
                print("ready", flush=True)
            if k > n + 200_000:  # the parent signals long before this; do not write forever if it does not
                time.sleep(0.01)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
