"""The live view of a run: a foxglove-sdk WebSocket server fed by the run's own log calls.

Foxglove and Lichtblick connect to it (subprotocol ``foxglove.sdk.v1``) as to a recorded file: the server and the
run's MCAP writer hang on one :class:`foxglove.Context` (:class:`~.mcap_log.RunLogger` takes the view's), so each
``Channel.log`` reaches both, and what a client receives is the file's message, byte for byte, at the same log
time. What the server streams (:data:`LIVE_TOPICS`): ``/tf``, ``/scene``, ``/state_100hz``, ``/state_50hz``, ``/log``
and, with video, ``/camera``; the 1 kHz ``/state`` stays in the file (a client could not keep up with it, and
viewers warn about topics above 60 Hz).

Time: the server has the time capability; the logger sets the view's clock (:meth:`LiveView.time`, a time frame
to every client) to each new log time before the messages logged at it, so the viewer's clock is the simulation's
(log time = simulation time, :data:`~.blocks.DEFAULT_T0_NS`).

A client that joins late gets new messages only (the SDK keeps no history): ``/tf`` (every body, 50 Hz) comes
within 20 ms, and ``/scene`` (about once a second) is *latched*: the server streams a live-only twin of the file's
``/scene`` channel (same topic, channel metadata :data:`LIVE_ONLY`; the MCAP writer's filter leaves it out), and
on every subscription to it the last scene is logged on the twin again, at the view's clock.

By default the server listens on 127.0.0.1 only. A client that reads slower than the run logs loses the oldest
messages (the SDK's per-client backlog, 1024 messages); the file never does. A paced run
(:class:`~.pacing.Pacer`) delivers everything.
"""

from __future__ import annotations

import socket
import threading
import time
import weakref
from typing import Any
from urllib.parse import quote

import foxglove
from foxglove.websocket import Capability, ServerListener

from .channels import capture_sdk_log, channel_schemas, topic_of

__all__ = ["DEFAULT_PORT", "LIVE_ONLY", "LIVE_TOPICS", "LOOPBACK", "LiveError", "LiveView"]

DEFAULT_PORT = 8765  # Foxglove's and Lichtblick's default for a WebSocket connection
LOOPBACK = "127.0.0.1"
#: the topics the server streams: the file's (not /state, 1 kHz), each message as the file has it
LIVE_TOPICS = ("/tf", "/scene", "/state_100hz", "/state_50hz", "/log", "/camera")
#: topics the server streams through a live-only twin, re-logged when a client subscribes
LATCHED_TOPICS = ("/scene",)
LIVE_ONLY = "spacerobot_mj.live"  # channel metadata key of a live-only channel: the MCAP writer leaves it out
POLL_S = 0.05  # how often a wait for a client looks again [s] (Ctrl-C stays immediate)
SUBSCRIBE_GRACE_S = 0.5  # a viewer subscribes its panels' topics one after another: wait this much more [s]
DRAIN_S = 0.3  # what a client is given to receive the last messages before the server stops [s]
#: how long close() waits for the listening socket to close [s] (foxglove-sdk 0.30.3's stop() returns before it is;
#: up to 0.35 s later on this loaded 2-core machine)
STOP_WAIT_S = 5.0


class LiveError(ValueError):
    """The live view cannot start (the port is taken, the host is not this machine's): bad input."""


class _Listener(ServerListener):
    """Subscriptions: one wakes :meth:`LiveView.wait_for_client`; one to a latched twin re-logs its last message."""

    def __init__(self, view: LiveView) -> None:
        self._view = weakref.ref(view)

    def on_subscribe(self, client: Any, channel: Any) -> None:
        view = self._view()
        if view is not None:
            view._subscribed(channel.id)


class LiveView:
    """A foxglove-sdk WebSocket server on its own :class:`foxglove.Context` (give it to a
    :class:`~.mcap_log.RunLogger` as ``live=``); see the module docstring.

    Args:
        host: the interface to listen on (default 127.0.0.1: this machine only).
        port: the TCP port (default 8765; 0: a free one, see :attr:`port`).

    Raises :class:`LiveError` if the server cannot listen there.
    """

    def __init__(self, host: str = LOOPBACK, port: int = DEFAULT_PORT) -> None:
        capture_sdk_log()  # foxglove-sdk's warnings (a second /scene channel: the twin) are not printed
        self.context = foxglove.Context()
        self._latched: dict[int, tuple[Any, bytes]] = {}  # twin channel id -> (twin, last payload)
        self._twins: dict[str, Any] = {}
        self._clock_ns = 0
        self._first_subscription = threading.Event()
        # Every streamed channel made before the server starts: a client is told of them all when it connects. (A
        # channel made while a client is connected is advertised to it before the server knows its id: a client
        # that subscribes at once is refused, "Unknown channel ID", foxglove-sdk 0.30.3.) The run's log gets these
        # channels back from the Context (same topic and schema).
        self._channels = []
        for key, schema in channel_schemas().items():
            topic = topic_of(key)
            if self.latches(topic):
                self.twin(topic, schema)
            elif self.streams(topic):
                self._channels.append(foxglove.Channel(topic, message_encoding="protobuf", schema=schema,
                                                       context=self.context))  # fmt: skip
        try:
            self._server = foxglove.start_server(
                name="spacerobot-mj", host=host, port=port, capabilities=[Capability.Time], context=self.context,
                server_listener=_Listener(self), channel_filter=self._filter,
            )  # fmt: skip
        except RuntimeError as exc:
            reason = " ".join(str(exc).split())
            raise LiveError(f"the live view cannot listen on {host}:{port}: {reason}") from None
        self.host, self.port = host, int(self._server.port)
        self._stop = weakref.finalize(self, self._server.stop)  # gone with the view, at the latest at exit

    # -- what goes where -----------------------------------------------------------------------------
    @staticmethod
    def streams(topic: str) -> bool:
        """The server streams this topic (:data:`LIVE_TOPICS`)."""
        return topic in LIVE_TOPICS

    @staticmethod
    def latches(topic: str) -> bool:
        """The server streams this topic through a latched live-only twin (:data:`LATCHED_TOPICS`)."""
        return topic in LATCHED_TOPICS

    @staticmethod
    def file_filter(channel: Any) -> bool:
        """The MCAP writer's channel filter: every channel but the live-only twins."""
        return LIVE_ONLY not in (channel.metadata or {})

    def _filter(self, channel: Any) -> bool:
        """The server's channel filter: the streamed topics, a latched one through its twin only."""
        if LIVE_ONLY in (channel.metadata or {}):
            return True
        return channel.topic in LIVE_TOPICS and channel.topic not in LATCHED_TOPICS

    def twin(self, topic: str, schema: foxglove.Schema) -> Any:
        """The live-only twin of a latched topic's channel (one per topic and view: a new run reuses it)."""
        twin = self._twins.get(topic)
        if twin is None:
            twin = foxglove.Channel(topic, message_encoding="protobuf", schema=schema, context=self.context,
                                    metadata={LIVE_ONLY: "latched"})  # fmt: skip
            self._twins[topic] = twin
        return twin

    def latch(self, twin: Any, data: bytes, t_ns: int) -> None:
        """Log ``data`` on a twin and keep it for the clients that subscribe later."""
        self._latched[twin.id()] = (twin, data)
        twin.log(data, log_time=t_ns)

    # -- the clock and the clients -------------------------------------------------------------------
    def time(self, t_ns: int) -> None:
        """Set the clients' clock to log time ``t_ns`` [ns] (a time frame to every client)."""
        self._clock_ns = t_ns
        self._server.broadcast_time(t_ns)

    def _subscribed(self, channel_id: int) -> None:  # the server's thread
        self._first_subscription.set()
        latched = self._latched.get(channel_id)
        if latched is not None:
            twin, data = latched
            twin.log(data, log_time=self._clock_ns)  # every subscriber of the twin gets it again

    def wait_for_client(self, timeout_s: float | None = None) -> bool:
        """Block until a client subscribes to a topic (then :data:`SUBSCRIBE_GRACE_S` more, for its other panels);
        False if ``timeout_s`` [s] passed first. Ctrl-C interrupts it."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while not self._first_subscription.wait(POLL_S):
            if deadline is not None and time.monotonic() >= deadline:
                return False
        time.sleep(SUBSCRIBE_GRACE_S)
        return True

    @property
    def url(self) -> str:
        """The WebSocket URL a viewer opens: ``ws://HOST:PORT``."""
        return f"ws://{self.host}:{self.port}"

    def foxglove_url(self) -> str:
        """The Foxglove app's address that opens this view."""
        return f"https://app.foxglove.dev/?ds=foxglove-websocket&ds.url={quote(self.url, safe='')}"

    @property
    def closed(self) -> bool:
        return not self._stop.alive

    def close(self) -> None:
        """Stop the server (after :data:`DRAIN_S` for the last messages, if a client subscribed): the clients see the
        connection close, nothing listens any more. Idempotent."""
        if not self._stop.alive:
            return
        if self._first_subscription.is_set():
            time.sleep(DRAIN_S)  # foxglove-sdk's stop() drops what its client queues still hold
        self._stop()
        deadline = time.monotonic() + STOP_WAIT_S
        while _listened_on(self.host, self.port) and time.monotonic() < deadline:
            time.sleep(POLL_S / 5)

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _listened_on(host: str, port: int) -> bool:
    """Something listens on ``host:port``: a socket of ours (address reuse on, so a closed connection's TIME_WAIT
    does not count) cannot bind there. Nothing connects to the server."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return True
    return False
