"""Child process for test_runlog: writes a run and dies part-way.

usage: python _killed_writer.py OUT.mcap MODE N
MODE raise: raise RuntimeError after N /state messages; MODE wait: print "ready" after N messages and keep
writing flat out (so the signal lands inside a record write as often as not) until the parent sends SIGTERM,
SIGINT or SIGKILL. MODE unguarded: like wait, but with RunLogger(handle_signals=False) (for experiments).
MODE process: N /state messages through a LoggerProcess (blocks of 100, flushed), print "ready", then sleep
until killed: the forked writer must finish the file on its own. MODE process-exit: the same, then os._exit at
once, without a word to the writer (which is then still building its logger: its "ready" is never read).
MODE process-spare: like process, the log written by the spare writer (two logs closed before it, OUT.k.mcap).
"""

import sys
import time

import mujoco
import numpy as np

from spacerobot_mj.runlog.mcap_log import DEFAULT_T0_NS, RunLogger
from spacerobot_mj.runlog.state import STATE_FIELDS
from spacerobot_mj.sim.mjcf import load_model


def values(k: int) -> dict:
    out = {}
    for f in STATE_FIELDS:
        out[f.name] = {"double": float(k), "int": k, "string": "s", "pose4": np.full(4, k), "repeated": np.full(4, k)}[
            f.kind
        ]
    return out


def columns(k0: int, k1: int) -> dict:
    ks = np.arange(k0, k1, dtype=float)
    kinds = {"double": ks, "int": ks.astype(int).tolist(), "string": ["s"] * len(ks)}
    kinds.update(pose4=np.repeat(ks[:, None], 4, axis=1), repeated=np.repeat(ks[:, None], 4, axis=1))
    return {f.name: kinds[f.kind] for f in STATE_FIELDS}


def main_process(path: str, n: int, exit_at_once: bool = False, spare: bool = False) -> None:
    from spacerobot_mj.runlog import process
    from spacerobot_mj.runlog.process import LoggerProcess

    model, _ = load_model()
    if spare:  # two logs closed: the second starts the spare writer, which takes the next once it is ready
        for k in range(2):
            LoggerProcess(path.removesuffix(".mcap") + f".{k}.mcap", model=model).close()
        deadline = time.monotonic() + 60
        while not (process._SPARE is not None and process._SPARE.ready()):
            if time.monotonic() > deadline:
                raise SystemExit("the spare writer never became ready")
            time.sleep(0.05)
    log = LoggerProcess(path, model=model, metadata={"mode": "process"})
    if spare and log._spare is None:
        raise SystemExit("the third log was not written by the spare writer")
    if exit_at_once:  # one block, then gone: the writer is still building its logger (~10 ms) when this exits
        log.write_states([DEFAULT_T0_NS + k * 1_000_000 for k in range(n)], columns(0, n))
        log.flush()
        import os

        os._exit(0)
    for k0 in range(0, n, 100):
        k1 = min(k0 + 100, n)
        log.write_states([DEFAULT_T0_NS + k * 1_000_000 for k in range(k0, k1)], columns(k0, k1))
        log.flush()
    print("ready", flush=True)
    time.sleep(600)


def main(path: str, mode: str, n: int) -> None:
    if mode in ("process", "process-exit", "process-spare"):
        main_process(path, n, exit_at_once=mode == "process-exit", spare=mode == "process-spare")
        return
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
            k += 1
            if k == n:
                if mode == "raise":
                    raise RuntimeError(f"controller diverged after {n} steps")
                print("ready", flush=True)
            if k > n + 200_000:  # the parent signals long before this; do not write forever if it does not
                time.sleep(0.01)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
