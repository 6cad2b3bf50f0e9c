"""The run's MCAP written by the two writers it could use: the mcap library and foxglove-sdk.

    python benchmarks/mcap_writers.py [--repeats N]

The workload is a real 5.1 run's file (every message, schema, metadata record and attachment of the
``run.mcap`` that ``RunResult.save`` writes): its records are read once, then written again by each writer,
interleaved within each repeat so that the machine's drift hits them alike. Payloads are already encoded; what
is timed is open, metadata, attachments, every message and close. Wall, process CPU (all threads: zstd's native
thread included) and the calling thread's CPU (what the run loop pays), min and median over the repeats.
Writes ``benchmarks/mcap_writers.json``. docs/benchmarks.md says which writer the package uses and why.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import foxglove
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

import spacerobot_mj as sr

HERE = Path(__file__).resolve().parent
CHUNK = 1024 * 1024  # the package's chunk size (output/mcap_log.py)


def workload(folder: Path) -> dict:
    """Every record of a 5.1 run's run.mcap, in file order."""
    result = sr.run(sr.load_scenario("insertion_constant_friction"))
    result.save(folder / "run", plots=False)
    with open(folder / "run" / "run.mcap", "rb") as f:
        r = make_reader(f)
        summ = r.get_summary()
        schemas = {ch.topic: summ.schemas[ch.schema_id] for ch in summ.channels.values()}
        messages = [(ch.topic, m.log_time, bytes(m.data)) for _, ch, m in r.iter_messages(log_time_order=False)]
        metadata = {m.name: dict(m.metadata) for m in r.iter_metadata()}
        attachments = [(a.name, a.media_type, a.log_time, bytes(a.data)) for a in r.iter_attachments()]
    return {"schemas": schemas, "messages": messages, "metadata": metadata, "attachments": attachments}


def write_mcap_library(path: Path, wl: dict) -> None:
    with open(path, "wb") as f:
        w = Writer(f, chunk_size=CHUNK, compression=CompressionType.ZSTD)
        w.start()
        for name, md in wl["metadata"].items():
            w.add_metadata(name, md)
        for name, media, t, data in wl["attachments"]:
            w.add_attachment(create_time=t, log_time=t, name=name, media_type=media, data=data)
        ids: dict[str, int] = {}
        for topic, t, data in wl["messages"]:
            if topic not in ids:
                s = wl["schemas"][topic]
                sid = w.register_schema(name=s.name, encoding=s.encoding, data=s.data)
                ids[topic] = w.register_channel(topic=topic, message_encoding="protobuf", schema_id=sid)
            w.add_message(channel_id=ids[topic], log_time=t, data=data, publish_time=t)
        w.finish()


def write_foxglove_sdk(path: Path, wl: dict, threads: int) -> None:
    ctx = foxglove.Context()
    options = MCAPWriteOptions(compression=MCAPCompression.Zstd, chunk_size=CHUNK, compression_threads=threads)
    w = foxglove.open_mcap(str(path), allow_overwrite=True, context=ctx, writer_options=options)
    for name, md in wl["metadata"].items():
        w.write_metadata(name, md)
    for name, media, t, data in wl["attachments"]:
        w.attach(log_time=t, create_time=t, name=name, media_type=media, data=data)
    channels: dict[str, foxglove.Channel] = {}
    for topic, t, data in wl["messages"]:
        if topic not in channels:
            s = wl["schemas"][topic]
            schema = foxglove.Schema(name=s.name, encoding=s.encoding, data=s.data)
            channels[topic] = foxglove.Channel(topic, message_encoding="protobuf", schema=schema, context=ctx)
        channels[topic].log(data, log_time=t)
    w.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        wl = workload(folder)
        path = folder / "again.mcap"
        writers = {
            "mcap library 1.x (pure Python)": lambda: write_mcap_library(path, wl),
            "foxglove-sdk, zstd in the caller (compression_threads=0)": lambda: write_foxglove_sdk(path, wl, 0),
            "foxglove-sdk, zstd on one native thread (compression_threads=1; the package's)": lambda: (
                write_foxglove_sdk(path, wl, 1)
            ),
        }
        for fn in writers.values():  # warm: imports, page cache
            fn()
        rows: dict[str, list[tuple[float, float, float, int]]] = {k: [] for k in writers}
        for _ in range(args.repeats):
            for name, fn in writers.items():
                w0, p0, t0 = time.perf_counter(), time.process_time(), time.thread_time()
                fn()
                w1, p1, t1 = time.perf_counter(), time.process_time(), time.thread_time()
                rows[name].append((w1 - w0, p1 - p0, t1 - t0, path.stat().st_size))
    out = {
        "messages": len(wl["messages"]),
        "payload_bytes": sum(len(m[2]) for m in wl["messages"]),
        "repeats": args.repeats,
        "writers": {},
    }
    print(f"{out['messages']} messages, {out['payload_bytes'] / 1e6:.2f} MB of payload; ms min / median")
    for name, rs in rows.items():
        cols = {key: [r[i] * 1e3 for r in rs] for i, key in enumerate(("wall_ms", "cpu_ms", "caller_cpu_ms"))}
        entry = {k: [round(min(v), 1), round(statistics.median(v), 1)] for k, v in cols.items()}
        entry["file_bytes"] = rs[0][3]
        out["writers"][name] = entry
        print(f"{name}: wall {entry['wall_ms']}, CPU {entry['cpu_ms']}, caller {entry['caller_cpu_ms']}")
    (HERE / "mcap_writers.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
    main()
