"""The live view of a run (spacerobot_mj.output.live), watched by a raw WebSocket client.

The client is the `websockets` package speaking foxglove-sdk's subprotocol ``foxglove.sdk.v1`` (as Foxglove and
Lichtblick do): text frames ``serverInfo`` and ``advertise``, a ``subscribe`` request, binary frames of opcode 1
(uint32 subscription, uint64 log time, payload) and 2 (uint64 time). What it receives is compared with the run's
MCAP file, read by mcap's own reader.
"""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from mcap.reader import make_reader
from websockets.sync.client import connect

from spacerobot_mj.core.loop import run
from spacerobot_mj.core.scenario import parse_scenario
from spacerobot_mj.output.live import LIVE_TOPICS, LOOPBACK, LiveError, LiveView
from spacerobot_mj.output.pacing import Pacer
from spacerobot_mj.output.run_sink import RunSink

from .helpers import hold_scenario, same_metrics, to_toml

HOLD_S = 2.6  # [s] of the hold scenario: ten blocks of 250 steps and a bit
PACE = 5.0  # the tests' pacing factor: fast, and a client keeps up (a real-time viewer gets the same messages)
CONNECT_S = 30.0  # a client's patience while the server comes up [s]
SUBSCRIBED = ("/tf", "/state_100hz", "/scene", "/log")


class Client(threading.Thread):
    """Connects to ``url`` (retrying until the server is up), subscribes to ``topics`` as they are advertised, and
    records every frame in arrival order until the server closes: ``("msg", topic, log time [ns], payload)`` and
    ``("time", t [ns])``."""

    def __init__(self, url: str, topics=SUBSCRIBED):
        super().__init__(daemon=True)
        self.url, self.topics = url, set(topics)
        self.frames: list[tuple] = []
        self.advertised: list[dict] = []
        self.subscribed = threading.Event()
        self.error: BaseException | None = None

    def run(self) -> None:
        try:
            deadline = time.monotonic() + CONNECT_S
            while True:
                try:
                    ws = connect(self.url, subprotocols=["foxglove.sdk.v1"], max_size=None, open_timeout=5)
                    break
                except OSError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.05)
            with ws:
                assert ws.subprotocol == "foxglove.sdk.v1"
                subs: dict[int, str] = {}
                for frame in ws:
                    if isinstance(frame, str):
                        msg = json.loads(frame)
                        if msg["op"] == "advertise":
                            self.advertised += msg["channels"]
                            req = []
                            for c in msg["channels"]:
                                if c["topic"] in self.topics:
                                    subs[len(subs) + 1] = c["topic"]
                                    req.append({"id": len(subs), "channelId": c["id"]})
                            if req:
                                ws.send(json.dumps({"op": "subscribe", "subscriptions": req}))
                                self.subscribed.set()
                    elif frame[0] == 1:
                        sub, log_time = struct.unpack_from("<IQ", frame, 1)
                        self.frames.append(("msg", subs[sub], log_time, bytes(frame[13:])))
                    elif frame[0] == 2:
                        self.frames.append(("time", struct.unpack_from("<Q", frame, 1)[0]))
        except Exception as exc:  # noqa: BLE001 - a closed connection ends the loop; anything else is reported
            if type(exc).__name__ not in ("ConnectionClosedOK", "ConnectionClosedError"):
                self.error = exc

    def messages(self, topic: str) -> list[tuple[int, bytes]]:
        return [(f[2], f[3]) for f in self.frames if f[0] == "msg" and f[1] == topic]


def file_messages(path: Path) -> dict[str, list[tuple[int, bytes]]]:
    out: dict[str, list[tuple[int, bytes]]] = {}
    with open(path, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((m.log_time, bytes(m.data)))
    return out


def hold(controller: str = "pd", duration: float = HOLD_S):
    return parse_scenario(hold_scenario(controller, duration=duration), "hold.toml")


def live_run(out: Path, sc, clients=(), before=None):
    """``sc`` paced at :data:`PACE` with a live view on a free port; ``clients`` made from its URL start before the
    run (``before(view)``, if given, is a sink of its own, first in line). Returns (result, clients, view)."""
    with LiveView(port=0) as view:
        started = [Client(view.url, **kw) for kw in clients]
        for c in started:
            c.start()
        for c in started:
            assert c.subscribed.wait(CONNECT_S), "the client never subscribed"
        pacer = Pacer(PACE)
        sinks = [*([before(view)] if before else []), pacer, RunSink(out, sc, view=view, pacer=pacer)]
        result = run(sc, sinks=sinks)
    for c in started:
        c.join(CONNECT_S)
        assert not c.is_alive() and c.error is None, c.error
    return result, started, view


# -- what a client receives --------------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_client_receives_tf_state_and_time_equal_to_the_file(tmp_path):
    """Every /tf and /state_100hz message of the run reaches the client, each payload the file's at the same log
    time; /scene payloads are the file's; the time frames are the streamed messages' log times, from 0 to the end,
    never going back (the viewer's clock is the simulation's; the SDK sends time frames and messages through
    different queues, so their order between them is not kept)."""
    result, (client,), _ = live_run(tmp_path, hold(), clients=[{}])
    assert result.status == "ok"
    file = file_messages(tmp_path / "run.mcap")
    for topic in ("/tf", "/state_100hz", "/log"):
        assert client.messages(topic) == file[topic], topic  # all of them, in order, byte for byte
    assert len(file["/tf"]) == len(range(0, result.trajectory.length, 20))  # 50 Hz
    assert {p for _, p in client.messages("/scene")} <= {p for _, p in file["/scene"]}
    times = [f[1] for f in client.frames if f[0] == "time"]
    assert times == sorted(set(times)) and times[0] == 0 and times[-1] == file["/state_100hz"][-1][0]
    assert set(times) == {t for topic in ("/tf", "/state_100hz", "/log") for t, _ in file[topic]}
    streamed = {c["topic"] for c in client.advertised}
    assert streamed == set(LIVE_TOPICS) and "/state" not in streamed  # the 1 kHz topic stays in the file


@pytest.mark.slow
def test_a_late_client_gets_the_scene_when_it_subscribes(tmp_path):
    """A client that joins mid-run does not wait for the next 1 Hz /scene: the view logs the last one again when
    the client subscribes."""
    late: list[Client] = []

    class JoinLate:  # a sink: starts the client once 0.5 s of the run is done
        def __init__(self, view):
            self.view = view

        def start(self, info):
            pass

        def block(self, traj, k0, k1):
            if k1 == 500:
                late.append(Client(self.view.url, topics=("/tf", "/scene")))
                late[0].start()
                assert late[0].subscribed.wait(CONNECT_S)

        def close(self, traj, status):
            pass

    live_run(tmp_path, hold(), before=JoinLate)
    (client,) = late
    client.join(CONNECT_S)
    first_tf, first_scene = client.messages("/tf")[0][0], client.messages("/scene")[0][0]
    periodic = [t for t, _ in file_messages(tmp_path / "run.mcap")["/scene"]]
    next_periodic = min(t for t in periodic if t >= first_tf)
    assert first_scene < next_periodic, (first_scene, first_tf, periodic)


# -- the run is the same -----------------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_live_paced_run_has_the_metrics_and_the_file_of_a_plain_run(tmp_path):
    """Pacing only sleeps and the view only listens: the metrics are a plain run's (but its wall time), and the
    MCAP file is the plain run's, byte for byte (same messages, order and chunks; the live-only /scene twin is
    not in it)."""
    sc = hold()
    (tmp_path / "plain").mkdir()
    (tmp_path / "live").mkdir()
    plain = run(sc, sinks=[RunSink(tmp_path / "plain", sc)])
    live, _, _ = live_run(tmp_path / "live", sc, clients=[{}])
    same_metrics(plain.metrics, live.metrics)
    assert (tmp_path / "live" / "run.mcap").read_bytes() == (tmp_path / "plain" / "run.mcap").read_bytes()


# -- where it listens, and for how long --------------------------------------------------------------------------


def _listening(port: int) -> list[str]:
    """The addresses this process listens on at ``port``."""
    conns = psutil.Process().net_connections(kind="inet")
    return [c.laddr.ip for c in conns if c.status == psutil.CONN_LISTEN and c.laddr.port == port]


def test_the_live_view_listens_on_loopback_only_and_not_after_close():
    view = LiveView(port=0)
    try:
        assert view.host == LOOPBACK and _listening(view.port) == [LOOPBACK]
        assert view.url == f"ws://127.0.0.1:{view.port}"
    finally:
        view.close()
    assert _listening(view.port) == []
    with pytest.raises(ConnectionRefusedError):
        socket.create_connection((LOOPBACK, view.port), timeout=2).close()


def test_close_returns_once_nothing_listens():
    """foxglove-sdk 0.30.3's stop() returns before its listening socket is closed (up to 0.35 s later on this
    machine, under load): close() waits until it is. Here the stop is made to take 0.3 s, always."""
    import weakref

    view = LiveView(port=0)
    stop = view._server.stop
    view._stop.detach()
    view._stop = weakref.finalize(view, lambda: threading.Timer(0.3, stop).start())
    view.close()
    assert _listening(view.port) == []


@pytest.mark.slow
def test_wait_for_client_returns_once_a_client_subscribes():
    """--live-wait's wait: False after its timeout without a client, True once a client has subscribed."""
    with LiveView(port=0) as view:
        assert view.wait_for_client(timeout_s=0.2) is False
        client = Client(view.url, topics=("/tf",))
        client.start()
        assert view.wait_for_client(timeout_s=CONNECT_S) is True
        assert client.subscribed.is_set()
    client.join(CONNECT_S)


def test_a_taken_port_is_a_live_error():
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(LiveError, match=f"cannot listen on 127.0.0.1:{port}"):
            LiveView(port=port)


def test_the_live_flags_need_live_and_bad_values_are_one_line(tmp_path):
    from .test_ux import hold_file, main_in

    for flags in (["--live-wait"], ["--port", "9"], ["--live-host", "0.0.0.0"], ["--live", "--realtime", "-1"],
                  ["--live", "--port", "70000"]):  # fmt: skip
        code, _, err = main_in(tmp_path, ["run", hold_file(tmp_path), "--no-output", *flags])
        assert code == 2 and err.count("\n") == 1, (flags, err)
        assert "add --live" in err or "--live" in flags, err


@pytest.mark.slow
def test_live_host_listens_there_and_warns(tmp_path, monkeypatch):
    """``--live-host HOST``: the server listens on HOST only (here 127.0.0.2, another loopback address), and the
    command first warns that anyone who reaches it can watch."""
    from .test_ux import hold_file, main_in

    seen: list[list[str]] = []
    set_clock = LiveView.time

    def time_and_look(self, t_ns):  # the first time the run sets the view's clock: where does it listen?
        if not seen:
            seen.append(_listening(self.port))
        set_clock(self, t_ns)

    monkeypatch.setattr(LiveView, "time", time_and_look)
    argv = ["run", hold_file(tmp_path), "--no-output", "--live", "--live-host", "127.0.0.2", "--port", "0",
            "--realtime", "0"]  # fmt: skip
    code, out, err = main_in(tmp_path, argv)
    assert code == 0, err
    assert "warning: --live-host 127.0.0.2" in err and "no authentication" in err, err
    assert "live view: ws://127.0.0.2:" in out, out
    assert seen == [["127.0.0.2"]]


@pytest.mark.slow
def test_a_taken_port_is_bad_input_in_one_line(tmp_path):
    from .test_ux import hold_file, main_in

    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        s.listen()
        port = s.getsockname()[1]
        code, out, err = main_in(tmp_path, ["run", hold_file(tmp_path), "--no-output", "--live", "--port", port])
    assert code == 2 and err.count("\n") == 1 and f"127.0.0.1:{port}" in err, err


BOOM = """
import numpy as np


class Boom:
    '''Holds still, then raises ``EXC`` at 0.6 s: a run that fails (controller_error) or is interrupted.'''

    def __init__(self, exc="RuntimeError"):
        self.exc = {"RuntimeError": RuntimeError, "KeyboardInterrupt": KeyboardInterrupt}[exc]

    def compute(self, obs, ref):
        if obs.t >= 0.6:
            raise self.exc("boom")
        return np.zeros(4)
"""


@pytest.mark.slow
@pytest.mark.parametrize("how", ["ok", "fails", "interrupted"])
def test_the_server_is_gone_when_the_run_ends_fails_or_is_interrupted(how, tmp_path):
    from spacerobot_mj import cli

    from .test_ux import hold_file, main_in

    (tmp_path / "boom.py").write_text(BOOM)
    argv = ["run", hold_file(tmp_path), "--no-output", "--live", "--port", "0", "--realtime", "0"]
    if how != "ok":
        exc = "RuntimeError" if how == "fails" else "KeyboardInterrupt"
        argv += ["--controller", f"{tmp_path / 'boom.py'}:Boom", "--set", f"exc='{exc}'"]
    code, out, err = main_in(tmp_path, argv)
    expected = {"ok": 0, "fails": cli.EXIT_DIVERGED, "interrupted": cli.EXIT_INTERRUPTED}[how]
    assert code == expected, (out, err)
    port = int(out.split("live view: ws://127.0.0.1:")[1].split()[0])
    assert _listening(port) == []
    assert "foxglove_layout_no_camera.json)" in out  # the layout without the camera panel: a run without --video
    assert "already exists" not in err  # foxglove-sdk's complaint about the /scene twin is not shown


# -- pacing ------------------------------------------------------------------------------------------------------


def test_the_pacer_sleeps_until_each_step_is_due(monkeypatch):
    """Against a fake clock: after step k the wall clock has reached (k + 1) dt / factor since step 0 (within the
    minimum sleep), and a late step is made up by the next ones."""
    from types import SimpleNamespace

    from spacerobot_mj.output import pacing

    clock = [100.0]
    monkeypatch.setattr(pacing.time, "perf_counter", lambda: clock[0])
    monkeypatch.setattr(pacing.time, "sleep", lambda s: clock.__setitem__(0, clock[0] + s))
    p = Pacer(2.0)
    p.start(SimpleNamespace(scenario=SimpleNamespace(control_dt_s=0.001)))
    p.step(None, 0)  # starts the clock: step 0 is due now
    wall0 = clock[0] - 0.001 / 2.0
    for k in range(1, 2000):
        clock[0] += 0.0001 if k != 700 else 0.05  # 0.1 ms of work a step; step 700 is 50 ms late
        p.step(None, k)
        due = wall0 + (k + 1) * 0.001 / 2.0
        assert clock[0] >= due - pacing.MIN_SLEEP_S or k in range(700, 800), k
    assert clock[0] == pytest.approx(wall0 + 2000 * 0.001 / 2.0, abs=pacing.MIN_SLEEP_S)  # on time at the end


def test_a_pacer_with_a_lead_runs_it_unpaced_and_ends_on_time(monkeypatch):
    """With a live view's lag as its lead (0.25 s), the first 0.25 s of simulated time run without a sleep, and the
    run with its play-out (the pacer's clock to T + lead) ends T / factor after step 0, not a block later."""
    from types import SimpleNamespace

    from spacerobot_mj.output import pacing

    clock, slept = [100.0], []
    monkeypatch.setattr(pacing.time, "perf_counter", lambda: clock[0])

    def sleep(s):
        slept.append(s)
        clock[0] += s

    monkeypatch.setattr(pacing.time, "sleep", sleep)
    dt, lead, T = 0.001, 0.25, 3.0
    p = Pacer(2.0, lead_s=lead)
    p.start(SimpleNamespace(scenario=SimpleNamespace(control_dt_s=dt)))
    start = clock[0]
    p.step(None, 0)
    for k in range(1, round(T / dt)):
        clock[0] += 0.0001  # 0.1 ms of work a step
        p.step(None, k)
        if (k + 1) * dt <= lead:
            assert not slept, k
    assert slept
    p.wait(T + lead)  # RunSink's play-out of the last block
    assert clock[0] == pytest.approx(start + T / 2.0, abs=pacing.MIN_SLEEP_S + dt)


def test_a_live_run_is_paced_with_the_views_lag_as_lead():
    from spacerobot_mj.output import make_sinks
    from spacerobot_mj.output.run_sink import LIVE_LAG_STEPS

    sc = hold()
    with LiveView(port=0) as view:
        pacer, _ = make_sinks(None, sc, mcap=False, live=view, realtime=1.0)
    assert pacer.lead_s == LIVE_LAG_STEPS * sc.control_dt_s
    (plain,) = make_sinks(None, sc, mcap=False, realtime=1.0)
    assert plain.lead_s == 0.0


# -- Gymnasium ---------------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_a_human_rendered_episode_streams_live(tmp_path):
    """``render_mode="human"``: the episode goes out to a live view at real time, /tf and /state_50hz of every 20
    ms, the plotted state that of the episode."""
    import gymnasium

    import spacerobot_mj.gym  # noqa: F401
    from spacerobot_mj.output.state_message import StateEncoder

    sc = tmp_path / "short.toml"
    sc.write_text(to_toml(hold_scenario("pd", duration=2.1)))
    env = gymnasium.make("spacerobot_mj/Insertion-v0", scenario=str(sc), render_mode="human")
    view = env.unwrapped.live_view
    assert _listening(view.port) == [LOOPBACK]
    client = Client(view.url, topics=("/tf", "/state_50hz"))
    client.start()
    assert client.subscribed.wait(CONNECT_S)
    env.reset(seed=0)
    assert env.render() is None
    while True:
        *_, terminated, truncated, info = env.step(np.zeros(4))
        if terminated or truncated:
            break
    env.close()
    client.join(CONNECT_S)
    assert client.error is None and _listening(view.port) == []
    assert info["status"] == "ok"
    n = len(range(0, 2101, 20))  # the episode's steps 0..2100, every 20th
    assert len(client.messages("/tf")) == n
    states = [StateEncoder().message_class.FromString(p) for _, p in client.messages("/state_50hz")]
    assert [s.t for s in states] == pytest.approx(np.arange(n) * 0.02, abs=1e-12)
    assert [t for t, _ in client.messages("/state_50hz")] == [20_000_000 * k for k in range(n)]
