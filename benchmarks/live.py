"""What the live view costs a run, and how well pacing keeps time: 5.1 with its MCAP, in one process.

    python benchmarks/live.py [--repeat N] [--no-paced]

Writes benchmarks/live_results.json and prints a table. Not part of the test suite: timings depend on the machine
and its load (2 shared cores here); the configurations are interleaved in each repeat, so drift hits them alike.

- **unpaced** (``--realtime 0``): the run with its MCAP (a), the same with a live view that no client watches (b),
  and with one client subscribed to every streamed topic (c). The cost of the view is (b - a) / a and (c - a) / a of
  the run's wall time, and the same of its CPU time (all the process's threads; the client is a process of its own
  on the same cores). An unpaced run logs faster than a client reads: the client loses messages (the SDK's backlog
  of 1024), which is counted.
- **paced** at 1x real time (what ``--live`` does): the CPU time of the run with a view, without and with a client,
  against the same paced run without a view (pacing itself costs CPU: thousands of sleeps and cold caches); the
  paced span (first step to the end of the run, start-up excluded, the server still up) against the 15 s
  simulated; what the client received against the file.
- **the command** ``spacerobot-mj run 5.1 --no-output --live --port 0 --realtime FACTOR`` for FACTOR 1, 2, 4, each
  a fresh process: its wall time (process start to exit) and the run's ``wall_time_s`` against 15 s / FACTOR.
- ``--client URL OUT``: the client itself (raw ``foxglove.sdk.v1`` over `websockets`), run as a subprocess.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import statistics
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENARIO = "insertion_constant_friction"


def client(url: str, out: str) -> None:
    """Subscribe to every advertised topic; on close write {topic: [(log time, sha1)]} and the time frames."""
    from websockets.sync.client import connect

    deadline = time.monotonic() + 60
    while True:
        try:
            ws = connect(url, subprotocols=["foxglove.sdk.v1"], max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)
    subs: dict[int, str] = {}
    got: dict[str, list] = {}
    times: list[int] = []
    ready = Path(out + ".ready")
    with ws:
        try:
            for frame in ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg["op"] == "advertise":
                        req = []
                        for ch in msg["channels"]:
                            subs[len(subs) + 1] = ch["topic"]
                            req.append({"id": len(subs), "channelId": ch["id"]})
                        ws.send(json.dumps({"op": "subscribe", "subscriptions": req}))
                        ready.write_text("subscribed\n")
                elif frame[0] == 1:
                    sub, t = struct.unpack_from("<IQ", frame, 1)
                    got.setdefault(subs[sub], []).append((t, hashlib.sha1(frame[13:]).hexdigest()))
                elif frame[0] == 2:
                    times.append(struct.unpack_from("<Q", frame, 1)[0])
        except Exception:  # noqa: BLE001 - the server closed the connection: the run is over
            pass
    Path(out).write_text(json.dumps({"messages": got, "times": times}))


def cpu_s() -> float:
    me = resource.getrusage(resource.RUSAGE_SELF)
    return me.ru_utime + me.ru_stime


def one(sc, live: bool, with_client: bool, factor: float, tmp: Path) -> dict:
    """One 5.1 run with its MCAP into ``tmp``; a live view (``live``), a client process, pacing (``factor`` > 0)."""
    from spacerobot_mj.core.loop import run
    from spacerobot_mj.output.live import LiveView
    from spacerobot_mj.output.pacing import Pacer
    from spacerobot_mj.output.run_sink import LIVE_LAG_STEPS, RunSink

    out = tmp / "run"
    out.mkdir(exist_ok=True)
    view = LiveView(port=0) if live else None
    proc, received = None, tmp / "client.json"
    if view is not None and with_client:
        received.unlink(missing_ok=True)
        ready = Path(str(received) + ".ready")
        ready.unlink(missing_ok=True)
        proc = subprocess.Popen([sys.executable, __file__, "--client", view.url, str(received)])
        while not ready.exists():
            time.sleep(0.01)
        time.sleep(0.5)  # its other subscriptions
    first_step = []

    class Timed(Pacer):
        def step(self, plant, k):
            if not first_step:
                first_step.append(time.perf_counter())
            super().step(plant, k)

    lead = LIVE_LAG_STEPS * sc.control_dt_s if live else 0.0  # as make_sinks paces a live run
    pacer = Timed(factor, lead) if factor > 0 else None
    c0, t0 = cpu_s(), time.perf_counter()
    sinks = [*([pacer] if pacer else []), RunSink(out, sc, view=view, pacer=pacer)]
    result = run(sc, sinks=sinks)
    end = time.perf_counter()
    wall, cpu = end - t0, cpu_s() - c0
    if view is not None:
        view.close()
    assert result.status == "ok", result.message
    row = {"wall_s": wall, "cpu_s": cpu, "paced_span_s": end - first_step[0] if first_step else None,
           "metrics": result.metrics}  # fmt: skip
    if proc is not None:
        proc.wait(timeout=60)
        row["client"] = _compare(json.loads(received.read_text()), out / "run.mcap")
    return row


def _compare(got: dict, mcap: Path) -> dict:
    """What the client received against the file: per topic, received / in the file, and whether each received
    (log time, payload) is the file's."""
    from mcap.reader import make_reader

    file: dict[str, set] = {}
    with open(mcap, "rb") as f:
        for _, ch, m in make_reader(f).iter_messages(log_time_order=False):
            file.setdefault(ch.topic, set()).add((m.log_time, hashlib.sha1(m.data).hexdigest()))
    out = {}
    for topic, msgs in got["messages"].items():
        if topic == "/scene":  # re-logged on subscription at the view's clock: the payload is the file's
            equal = {h for _, h in msgs} <= {h for _, h in file[topic]}
        else:
            equal = {tuple(m) for m in msgs} <= file[topic]
        out[topic] = {"received": len(msgs), "in_file": len(file.get(topic, ())), "payloads_equal": equal}
    times = got["times"]
    out["time_frames"] = {
        "count": len(times),
        "increasing": times == sorted(times),
        "last_ns": times[-1] if times else None,
    }
    return out


FACTORS = (1.0, 2.0, 4.0)


def command(factor: float) -> dict:
    """``spacerobot-mj run 5.1 --no-output --live --port 0 --realtime FACTOR`` in a fresh process."""
    argv = [sys.executable, "-m", "spacerobot_mj.cli", "run", SCENARIO, "--no-output", "--live", "--port", "0",
            "--realtime", repr(factor)]  # fmt: skip
    t0 = time.perf_counter()
    p = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    wall = time.perf_counter() - t0
    assert p.returncode == 0, p.stderr
    run_wall = float(p.stdout.split("; wall ")[1].split(" s")[0])
    return {"factor": factor, "process_s": wall, "wall_time_s": run_wall, "simulated_over_factor_s": 15.0 / factor,
            "load_average": os.getloadavg()[0]}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--no-paced", action="store_true", help="skip the paced runs (15 s / factor each)")
    ap.add_argument("--client", nargs=2, metavar=("URL", "OUT"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.client:
        client(*args.client)
        return
    from spacerobot_mj.core.loop import run
    from spacerobot_mj.core.scenario import load_scenario

    sc = load_scenario(SCENARIO)
    run(sc)  # warm-up: the compiled kernels loaded once
    configs = {"plain": (False, False), "live, no client": (True, False), "live, 1 client": (True, True)}
    rows: dict[str, list] = {k: [] for k in configs}
    paced: dict[str, list] = {"plain": [], "live, no client": [], "live, 1 client": []}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeat):
            for name, (live, cl) in configs.items():
                rows[name].append(one(sc, live, cl, 0.0, Path(tmp)))
                print(f"repeat {r + 1}, unpaced, {name}: {rows[name][-1]['wall_s']:.3f} s", flush=True)
        if not args.no_paced:
            for r in range(max(1, args.repeat // 2)):
                for name in paced:
                    paced[name].append(one(sc, *configs[name], 1.0, Path(tmp)))
                    print(f"repeat {r + 1}, paced 1x, {name}: span {paced[name][-1]['paced_span_s']:.3f} s", flush=True)
    commands = [] if args.no_paced else [command(f) for f in FACTORS]

    def med(rs: list, key: str) -> float:
        return statistics.median(x[key] for x in rs)

    def received(rs: list) -> str:
        got = rs[-1].get("client")
        if not got:
            return "-"
        counts = ", ".join(f"{t} {v['received']}/{v['in_file']}" for t, v in sorted(got.items()) if t.startswith("/"))
        equal = all(v["payloads_equal"] for t, v in got.items() if t.startswith("/"))
        return f"{counts}; payloads the file's: {equal}"

    same = {json.dumps({k: v for k, v in r["metrics"].items() if k != "wall_time_s"}, sort_keys=True, default=str)
            for rs in (*rows.values(), *paced.values()) for r in rs}  # fmt: skip
    import spacerobot_mj

    res: dict = {"scenario": SCENARIO, "package": str(Path(spacerobot_mj.__file__).parent), "repeat": args.repeat,
                 "cpu": os.cpu_count(), "load_average": os.getloadavg(), "metrics_identical": len(same) == 1,
                 "unpaced": {}, "paced_1x": {}}  # fmt: skip
    lines = [f"5.1 with its MCAP, medians of {args.repeat} interleaved runs ({os.cpu_count()} cores, load average "
             f"{os.getloadavg()[0]:.1f} at the end); cost = over the same run without a live view; metrics of every "
             f"run identical but wall_time_s: {len(same) == 1}", "",
             "| configuration | wall [s] | cost (wall) | CPU [s] | cost (CPU) | paced span [s] | client received |",
             "|---|---|---|---|---|---|---|"]  # fmt: skip
    for label, table, key in (("unpaced", rows, "unpaced"), ("paced 1x", paced, "paced_1x")):
        if not table["plain"]:
            continue
        base_w, base_c = med(table["plain"], "wall_s"), med(table["plain"], "cpu_s")
        for name, rs in table.items():
            w, c = med(rs, "wall_s"), med(rs, "cpu_s")
            span = med(rs, "paced_span_s") if rs[0]["paced_span_s"] is not None else None
            res[key][name] = {"wall_s": w, "cpu_s": c, "wall_cost": w / base_w - 1, "cpu_cost": c / base_c - 1,
                              "paced_span_s": span, "client": rs[-1].get("client"),
                              "runs": [{k: v for k, v in r.items() if k != "metrics"} for r in rs]}  # fmt: skip
            lines.append(f"| {label}, {name} | {w:.3f} | {100 * (w / base_w - 1):+.1f} % | {c:.3f} | "
                         f"{100 * (c / base_c - 1):+.1f} % | {'-' if span is None else f'{span:.2f}'} | "
                         f"{received(rs)} |")  # fmt: skip
    res["command"] = commands
    if commands:
        lines += ["", "| `run --live --realtime F` | 15 s / F | process wall [s] | the run's wall_time_s [s] | load |",
                  "|---|---|---|---|---|"]  # fmt: skip
        lines += [f"| F = {c['factor']:g} | {c['simulated_over_factor_s']:.2f} | {c['process_s']:.2f} | "
                  f"{c['wall_time_s']:.2f} | {c['load_average']:.1f} |" for c in commands]  # fmt: skip
    (HERE / "live_results.json").write_text(json.dumps(res, indent=1) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
