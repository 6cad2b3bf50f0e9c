"""One run as an MCAP file that Foxglove opens: ``/tf``, ``/scene``, ``/state``, ``/log``, ``/camera``.

:class:`RunLogger` is a sink fed by the run loop (data flows one way: loop -> trajectory -> sinks); it computes
nothing about the run.
Channels (protobuf, zstd chunks):

========== =========================== =====================================================
topic      schema                      content
========== =========================== =====================================================
/tf        foxglove.FrameTransforms    every body's pose in its parent body's frame (the MJCF body tree), 50 Hz
/scene     foxglove.SceneUpdate        the MJCF geoms, one frame-locked entity per body, about once a second
/state     spacerobot.State            the time series of :data:`state.STATE_FIELDS`, every control step
/state_100hz spacerobot.State          the same, every 10 ms
/state_50hz spacerobot.State           the same, every 20 ms: what the layout plots (viewers warn above 60 Hz)
/log       foxglove.Log                run events (stage change, contact, jam, ...)
/camera    foxglove.CompressedVideo    H.264 Annex B, one frame per message, frame_id ``camera``
========== =========================== =====================================================

Time: the caller passes ``t_ns = t0_ns + step * dt_ns`` from its integer step counter; it is the log time,
the publish time and every message's ``timestamp``. The default ``t0_ns`` is 0: log time is simulation time, and
the same run gives the same bytes. Per-topic log times must not decrease (checked). Messages are held until
:meth:`RunLogger.flush` (the run sink flushes once per block) and written sorted by log time, so the file is in
log-time order across topics too: a streaming reader never sees time run backwards. A live view
(:class:`~.live.LiveView`, ``live=``) is fed by the same log calls: its Context is the logger's, so one
``Channel.log`` reaches the file and the WebSocket clients. A live run :meth:`~RunLogger.seal` ends a block instead of
flushing it, and :meth:`~RunLogger.release` hands its messages out as the paced run's clock passes their log times
(the file gets the same messages in the same order and chunks as with :meth:`~RunLogger.flush`).

The writer is foxglove-sdk's (its Rust MCAP writer, one :class:`foxglove.Context` per log: the channels a live
view could subscribe to are the file's), zstd chunks compressed on one native thread (pinned: the bytes depend on
whether zstd runs threaded), and every :meth:`RunLogger.flush` ends the chunk, so the file is on disk as the run goes:
a run killed with SIGKILL leaves a file that mcap's stream reader reads up to its last flush. A write that fails
(disk full, a vanished folder) raises ``OSError`` at that flush or at ``close``, naming the file: foxglove-sdk
reports it there, not at each message (its per-message complaints are captured, not printed).

A logger without a file (``path=None``) only feeds its live view (a Gymnasium episode watched live).

Closing: the file is written as ``<path>.part`` and renamed to ``path`` by :meth:`RunLogger.close`, so ``path``
only ever holds a finished, indexed file (a SIGKILL or power loss leaves only the ``.part``). ``close`` runs on
every exit of a ``with`` block: exceptions, ``KeyboardInterrupt``, and SIGTERM, which is turned into
:class:`~.interrupts.Terminated` while a logger is open; Ctrl-C/SIGTERM are deferred while a record or the
summary is being written (:mod:`.interrupts`); a logger that is garbage-collected or still open at
interpreter exit is closed too.
"""

from __future__ import annotations

import errno
import json
import os
import weakref
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import foxglove
import mujoco
import numpy as np
from foxglove.mcap import MCAPCompression, MCAPWriteOptions
from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from ..core.interrupts import GUARD, SignalGuard, Terminated
from .blocks import DEFAULT_T0_NS, BlockLayout, BlockWriter
from .channels import COMPANION_TOPICS, TOPICS, capture_sdk_log, message_schema, topic_of
from .scene import BodyFrames, scene_entities
from .state_message import STATE_FIELDS, StateBlockEncoder, StateEncoder, StateField

if TYPE_CHECKING:
    from .live import LiveView

__all__ = ["COMPANION_TOPICS", "DEFAULT_T0_NS", "LOG_LEVELS", "TOPICS", "RunLogger", "Terminated"]

# DEFAULT_T0_NS (from .blocks) = 0: log time = simulation time (a fixed value makes files reproducible)
SCENE_PERIOD_NS = 1_000_000_000  # /scene republished every 1 s of log time (late joiners, paused viewers)
METADATA_NAME = "run"
CAMERA_FRAME = "camera"
LOG_LEVELS = {
    "debug": Log.DEBUG,
    "info": Log.INFO,
    "warning": Log.WARNING,
    "warn": Log.WARNING,
    "error": Log.ERROR,
    "fatal": Log.FATAL,
}
_NS = 1_000_000_000


def _json_default(obj: Any) -> Any:
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"metadata value of type {type(obj).__name__} is not JSON serialisable")


def _metadata_strings(metadata: Mapping[str, object]) -> dict[str, str]:
    return {
        str(k): v if isinstance(v, str) else json.dumps(v, sort_keys=True, default=_json_default)
        for k, v in metadata.items()
    }


#: a held message: (log time [ns], call order, channel id, payload)
Held = tuple[int, int, int, bytes]


class _Held:
    """Messages logged but not yet handed to foxglove-sdk: the block being built (``pending``), then the sealed
    blocks, each sorted by log time (ties in call order), handed out in order; one MCAP chunk per sealed block."""

    def __init__(self) -> None:
        self.pending: list[Held] = []
        self.sealed: deque[list[Held]] = deque()
        self.cursor = 0  # messages of sealed[0] already handed out
        self.seq = 0
        self.clock = -1  # the last log time given to ``time`` [ns]

    def add(self, t_ns: int, cid: int, data: bytes) -> None:
        self.pending.append((t_ns, self.seq, cid, data))
        self.seq += 1

    def seal(self) -> None:
        if self.pending:
            self.pending.sort(key=lambda m: (m[0], m[1]))
            self.sealed.append(self.pending)
            self.pending = []

    def release(self, logs: Mapping[int, Callable[..., Any]], until_ns: int | None, end_chunk: Callable[[], None],
                time: Callable[[int], None] | None = None, streamed: frozenset[int] = frozenset()) -> None:  # fmt: skip
        """Hand out the sealed messages with log time <= ``until_ns`` (all if None) to ``logs[channel id]``, calling
        ``end_chunk`` after each block handed out whole; ``time(t)`` before the first message at a new log time on
        a ``streamed`` channel (a live view's clock)."""
        while self.sealed:
            block, i = self.sealed[0], self.cursor
            n = len(block)
            if time is None and until_ns is None:  # the file alone: every message, the run's hot path
                for t_ns, _, cid, data in block[i:] if i else block:
                    logs[cid](data, log_time=t_ns)
                i = n
            else:
                while i < n:
                    t_ns, _, cid, data = block[i]
                    if until_ns is not None and t_ns > until_ns:
                        break
                    if time is not None and t_ns > self.clock and cid in streamed:
                        time(t_ns)
                        self.clock = t_ns
                    logs[cid](data, log_time=t_ns)
                    i += 1
            if i < n:
                self.cursor = i
                return
            self.sealed.popleft()
            self.cursor = 0
            end_chunk()


#: foxglove-sdk's error names (its Rust io::ErrorKind) -> errno, for the OSError a failed write raises
_ERRNO = {"StorageFull": errno.ENOSPC, "NotFound": errno.ENOENT, "PermissionDenied": errno.EACCES,
          "ReadOnlyFilesystem": errno.EROFS, "QuotaExceeded": errno.EDQUOT}  # fmt: skip


def _os_error(exc: BaseException, path: Path | None) -> OSError:
    """foxglove-sdk's RuntimeError of a failed write (or its OSError) as an OSError naming ``path``."""
    if isinstance(exc, OSError):
        return OSError(exc.errno, exc.strerror or str(exc), str(path))
    text = " ".join(str(exc).split())
    code = next((v for k, v in _ERRNO.items() if k in text), None)
    if code is None:  # the SDK's message names no kind ("I/O error from writing"): a full disk is one we can see
        code = errno.ENOSPC if _no_space_left(path) else errno.EIO
    return OSError(code, f"{os.strerror(code)} ({text})", str(path))


def _no_space_left(path: Path | None) -> bool:
    """Whether the file system of ``path`` has less room left for this process than one chunk (1 MiB)."""
    if path is None:  # a live view without a file
        return False
    try:
        st = os.statvfs(Path(path).parent)
        return st.f_bavail * st.f_frsize < 1024 * 1024
    except OSError:
        return False


def _finish(writer: Any, logs: dict[int, Any], part: Path | None, final: Path | None, guard: SignalGuard,
            guarded: bool, held: _Held) -> None:  # fmt: skip
    """Log what is held, write the summary and footer, close the file, publish it under its final name.

    Ctrl-C/SIGTERM arriving meanwhile are raised once the file is complete. Runs once per logger: from
    :meth:`RunLogger.close`, or when the logger is garbage-collected or the interpreter exits.
    """
    try:
        with guard.critical():
            try:
                held.seal()  # what was held since the last flush
                held.release(logs, None, _nothing)
            finally:
                if writer is not None:
                    try:
                        writer.close()
                    except RuntimeError as exc:
                        raise _os_error(exc, part) from None
            if part is not None and final is not None:
                os.replace(part, final)
    finally:
        if guarded:
            guard.release()


def _nothing() -> None:
    pass


class _Tee:
    """A file channel and its live-only twin: one log call, the same payload to both (and the view keeps the last
    one for clients that subscribe later)."""

    def __init__(self, channel: Any, twin: Any, view: LiveView) -> None:
        self.channel, self.twin, self.view = channel, twin, view

    def log(self, data: bytes, *, log_time: int) -> None:
        self.channel.log(data, log_time=log_time)
        self.view.latch(self.twin, data, log_time)


class RunLogger:
    """Writes one run to an MCAP file (and/or its live view); use as a context manager.

    Args:
        path: output file (``.mcap``); written as ``<path>.part`` until closed. None: no file (``live`` only).
        metadata: run description stored as MCAP metadata ``"run"``; values that are not ``str`` are
            JSON-encoded (sorted keys; numpy values as lists).
        attachments: ``(name, media_type, data)`` files stored in the MCAP (e.g. the MJCF as
            ``application/xml``, the scenario as ``application/toml``).
        model: the compiled model; needed by :meth:`write_tf` and :meth:`write_scene`.
        state_fields: the ``/state`` schema (default :data:`state.STATE_FIELDS`).
        t0_ns: log time of step 0 [ns]; also the attachments' log and create time.
        scene_period_ns: :meth:`write_tf` republishes ``/scene`` when this much log time [ns] has passed
            since the last one (0 disables the automatic republishing).
        handle_signals: while open, defer Ctrl-C/SIGTERM out of record writes and turn SIGTERM into
            :class:`~.interrupts.Terminated` (main thread, default handlers only; see :mod:`.interrupts`).
        chunk_size: uncompressed bytes per zstd chunk [B].
        blocks: the run's :class:`~.blocks.BlockLayout`; needed by :meth:`write_block` (with ``model``).
        live: a :class:`~.live.LiveView` to feed from the same log calls (its Context becomes the logger's).
    """

    def __init__(
        self,
        path: str | os.PathLike[str] | None,
        *,
        metadata: Mapping[str, object] | None = None,
        attachments: Iterable[tuple[str, str, bytes]] = (),
        model: mujoco.MjModel | None = None,
        state_fields: Sequence[StateField] = STATE_FIELDS,
        t0_ns: int = DEFAULT_T0_NS,
        scene_period_ns: int = SCENE_PERIOD_NS,
        handle_signals: bool = True,
        chunk_size: int = 1024 * 1024,
        blocks: BlockLayout | None = None,
        live: LiveView | None = None,
    ) -> None:
        self.path = Path(path) if path is not None else None
        self.t0_ns = int(t0_ns)
        self.scene_period_ns = int(scene_period_ns)
        self.live = live
        self._closed = False
        self._part = self.path.with_name(self.path.name + ".part") if self.path is not None else None
        self._state = StateEncoder(state_fields)  # schema errors raise before any file is created
        self._state_block: StateBlockEncoder | None = None
        self._frames = BodyFrames(model) if model is not None else None
        self._blocks = BlockWriter(blocks, model) if blocks is not None and model is not None else None
        self._scene = SceneUpdate(entities=scene_entities(model)) if model is not None else None
        guarded = handle_signals and GUARD.acquire()
        self._guard = GUARD if guarded else SignalGuard()  # an uninstalled guard never defers anything
        capture_sdk_log()
        self._context = live.context if live is not None else foxglove.Context()
        self._writer: Any = None
        if self._part is not None:
            options = MCAPWriteOptions(compression=MCAPCompression.Zstd, chunk_size=chunk_size, compression_threads=1)
            try:
                self._writer = foxglove.open_mcap(
                    str(self._part), allow_overwrite=True, context=self._context, writer_options=options,
                    channel_filter=live.file_filter if live is not None else None,
                )  # fmt: skip
            except BaseException as exc:
                if guarded:
                    GUARD.release()
                if isinstance(exc, OSError | RuntimeError):
                    raise _os_error(exc, self._part) from None
                raise
        self._held = _Held()  # logged messages until they are handed to the SDK (flush / release)
        self._by_id: dict[int, Any] = {}  # our channel id -> the SDK channel's log (a _Tee's for a latched topic)
        self._streamed: frozenset[int] = frozenset()  # our ids of the channels the live view streams
        self._finalizer = weakref.finalize(
            self, _finish, self._writer, self._by_id, self._part, self.path, self._guard, guarded, self._held
        )
        self._channels: dict[str, int] = {}
        self._last_ns: dict[str, int] = {}
        self._tf, self._tf_slots = self._tf_message()
        self._video = CompressedVideo(frame_id=CAMERA_FRAME, format="h264")
        self._log = Log(name="spacerobot_mj")
        self._next_scene_ns: int | None = None
        try:
            if metadata and self._writer is not None:
                strings = _metadata_strings(metadata)
                with self._guard.critical():
                    self._writer.write_metadata(METADATA_NAME, strings)
            for name, media_type, data in attachments:
                self.attach(name, media_type, data)
        except RuntimeError as exc:
            self.close()
            raise _os_error(exc, self._part) from None
        except BaseException:
            self.close()
            raise

    # -- lifecycle -----------------------------------------------------------------------------------

    def __enter__(self) -> RunLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def closed(self) -> bool:
        return self._closed

    def flush(self) -> None:
        """Write the messages held since the last flush, sorted by log time (ties in call order), and end the chunk."""
        self.seal()
        self.release()

    def seal(self) -> None:
        """End the block being logged: its messages, sorted by log time (ties in call order), become one chunk,
        handed to the file (and the live view) by :meth:`release`."""
        self._held.seal()

    def release(self, until_ns: int | None = None) -> None:
        """Hand the sealed messages with log time <= ``until_ns`` (all if None) to the file and the live view, in
        order, ending the chunk after each sealed block; the live view's clock is set to each new log time before
        its messages. A failed write raises ``OSError`` here."""
        held = self._held
        if not held.sealed:
            return
        guard = self._guard
        guard.busy = True  # inline guard.critical(): a message is logged whole
        try:
            live = self.live
            if live is None:
                held.release(self._by_id, until_ns, self._end_chunk)
            else:
                held.release(self._by_id, until_ns, self._end_chunk, live.time, self._streamed)
        except RuntimeError as exc:
            raise _os_error(exc, self._part) from None
        finally:
            guard.busy = False
        if guard.pending is not None:
            guard.raise_pending()

    def _end_chunk(self) -> None:
        if self._writer is not None:
            self._writer.flush()  # ends the chunk: on disk now; a failed write raises here

    def close(self) -> None:
        """Finish the file (summary, indexes, footer), close it and rename it to ``path``. Idempotent."""
        if self._closed:
            return
        self._closed = True
        self._finalizer()  # writes what is still held, then the summary

    # -- channels ------------------------------------------------------------------------------------

    def _register(self, key: str, schema: foxglove.Schema) -> int:
        if self._closed:
            raise ValueError(f"write to {TOPICS.get(key, key)} after the logger was closed")
        topic = topic_of(key)
        # A Context hands back its channel of the same topic, encoding, schema and metadata: a live view's own
        channel = foxglove.Channel(topic, message_encoding="protobuf", schema=schema, context=self._context)
        cid = len(self._by_id) + 1
        live = self.live
        if live is not None and live.latches(topic):
            self._by_id[cid] = _Tee(channel, live.twin(topic, schema), live).log
        else:
            self._by_id[cid] = channel.log
        if live is not None and live.streams(topic):
            self._streamed = self._streamed | {cid}
        self._channels[key] = cid
        self._last_ns[key] = -1
        return cid

    def _channel(self, key: str, message_class: Any) -> int:
        cid = self._channels.get(key)
        if cid is None:
            cid = self._register(key, message_schema(message_class))
        return cid

    def _state_channel(self, key: str) -> int:
        cid = self._channels.get(key)
        if cid is None:
            cid = self._register(key, foxglove.Schema(name=self._state.schema_name, encoding="protobuf",
                                                      data=self._state.schema_data()))  # fmt: skip
        return cid

    def _add(self, key: str, cid: int, t_ns: int, data: bytes) -> None:
        if self._closed:
            raise ValueError(f"write to {TOPICS.get(key, key)} after the logger was closed")
        if t_ns < self._last_ns[key]:
            raise ValueError(f"{key}: log time {t_ns} ns is before the previous {self._last_ns[key]} ns")
        self._last_ns[key] = t_ns
        self._held.add(t_ns, cid, data)

    # -- topics --------------------------------------------------------------------------------------

    def write_state(self, t_ns: int, values: Mapping[str, Any]) -> None:
        """Log one ``/state`` message; ``values`` holds exactly the schema's field names (numpy arrays OK).

        Args:
            t_ns: log time [ns].
            values: field name -> value, units as documented in :data:`state.STATE_FIELDS`.
        """
        cid = self._state_channel("state")
        self._add("state", cid, t_ns, self._state.encode(t_ns, values))

    def write_states(self, t_ns: Sequence[int], columns: Mapping[str, Any], key: str = "state") -> None:
        """Log a block of ``/state`` messages at once (:class:`~.state.StateBlockEncoder`); the same bytes on the
        wire decode to the same messages as :meth:`write_state`, per-message cost a fraction.

        Args:
            t_ns: log times [ns], one per message, not decreasing.
            columns: field name -> a column of ``len(t_ns)`` values (repeated fields: (n, length), fixed by the
                first block).
            key: ``"state"`` or a companion (:data:`COMPANION_TOPICS`), the same schema.
        """
        cid = self._state_channel(key)
        if self._state_block is None:
            lengths = {
                f.name: int(np.shape(columns[f.name])[1]) if np.ndim(columns[f.name]) == 2 else 4
                for f in self._state.fields
                if f.kind == "repeated"
            }
            self._state_block = StateBlockEncoder(self._state.fields, lengths)
        for t, payload in zip(t_ns, self._state_block.encode(t_ns, columns), strict=True):
            self._add(key, cid, int(t), payload)

    def write_block(self, k0: int, k1: int, rows: Mapping[str, Any]) -> None:
        """Log steps [k0, k1) of a run on ``/state``, its companions and ``/tf`` from the recorded rows
        (:func:`.blocks.block_rows`); needs ``blocks=`` and ``model=``."""
        if self._blocks is None:
            raise ValueError("RunLogger needs blocks= and model= to write a block")
        self._blocks.write(self, k0, k1, rows)

    def _tf_message(self) -> tuple[FrameTransforms | None, list[tuple[Any, Any, Any]]]:
        """The reused /tf message and its per-body (timestamp, translation, rotation) handles."""
        if self._frames is None:
            return None, []
        msg = FrameTransforms()
        for name, parent in zip(self._frames.names, self._frames.parents, strict=True):
            msg.transforms.add(parent_frame_id=parent, child_frame_id=name)
        # Sub-message handles resolved once: the per-step update only writes numbers.
        return msg, [(tr.timestamp, tr.translation, tr.rotation) for tr in msg.transforms]

    def write_tf(self, t_ns: int, data: mujoco.MjData) -> None:
        """Log the body poses on ``/tf``, each in its parent body's frame (kinematics of ``data`` must be current);
        republish ``/scene`` ~1 Hz.

        Args:
            t_ns: log time [ns].
            data: the simulation state.
        """
        if self._frames is None or self._tf is None:
            raise ValueError("RunLogger needs model= to write /tf")
        self.write_tf_poses(t_ns, *self._frames.local_poses(data))

    def write_tf_poses(self, t_ns: int, pos: Any, quat: Any) -> None:
        """:meth:`write_tf` from the bodies' positions ``(n, 3)`` [m] and orientations ``(n, 4)`` (w, x, y, z) in
        their parents' frames, in :class:`~.scene.BodyFrames` order (what ``BodyFrames.local_poses`` returns)."""
        if self._frames is None or self._tf is None:
            raise ValueError("RunLogger needs model= to write /tf")
        if self.scene_period_ns > 0 and (self._next_scene_ns is None or t_ns >= self._next_scene_ns):
            self.write_scene(t_ns)
        sec, nsec = divmod(t_ns, _NS)
        pos, quat = np.asarray(pos), np.asarray(quat)
        for (stamp, tr, rot), p, q in zip(self._tf_slots, pos.tolist(), quat.tolist(), strict=True):
            stamp.seconds = sec
            stamp.nanos = nsec
            tr.x, tr.y, tr.z = p
            rot.w, rot.x, rot.y, rot.z = q
        cid = self._channels.get("tf") or self._channel("tf", FrameTransforms)
        self._add("tf", cid, t_ns, self._tf.SerializeToString())

    def write_scene(self, t_ns: int) -> None:
        """Log the robot's geometry on ``/scene`` (call at the start and about once a second).

        Args:
            t_ns: log time [ns].
        """
        if self._scene is None:
            raise ValueError("RunLogger needs model= to write /scene")
        sec, nsec = divmod(t_ns, _NS)
        for entity in self._scene.entities:
            entity.timestamp.seconds = sec
            entity.timestamp.nanos = nsec
        cid = self._channels.get("scene") or self._channel("scene", SceneUpdate)
        self._add("scene", cid, t_ns, self._scene.SerializeToString())
        self._next_scene_ns = t_ns + self.scene_period_ns

    def log(self, t_ns: int, level: str, message: str) -> None:
        """Log a run event on ``/log``.

        Args:
            t_ns: log time [ns].
            level: one of ``debug``, ``info``, ``warning`` (``warn``), ``error``, ``fatal`` (any case).
            message: the event text.
        """
        try:
            lvl = LOG_LEVELS[level.lower()]
        except KeyError:
            raise ValueError(f"unknown log level {level!r}; valid: {', '.join(LOG_LEVELS)}") from None
        msg = self._log
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, _NS)
        msg.level = lvl
        msg.message = message
        cid = self._channels.get("log") or self._channel("log", Log)
        self._add("log", cid, t_ns, msg.SerializeToString())

    def write_video(self, t_ns: int, annexb: bytes) -> None:
        """Log one H.264 frame (Annex B, SPS/PPS with every keyframe, no B-frames) on ``/camera``.

        Args:
            t_ns: log time [ns] of the rendered simulation state.
            annexb: the frame's NAL units, e.g. from :meth:`video.VideoRecorder.frame`.
        """
        msg = self._video
        msg.timestamp.seconds, msg.timestamp.nanos = divmod(t_ns, _NS)
        msg.data = annexb
        cid = self._channels.get("camera") or self._channel("camera", CompressedVideo)
        self._add("camera", cid, t_ns, msg.SerializeToString())

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        """Store a file in the MCAP (log and create time = ``t0_ns``, for reproducible files); nothing without a
        file."""
        if self._closed:
            raise ValueError("attach after the logger was closed")
        if self._writer is None:
            return
        with self._guard.critical():
            try:
                self._writer.attach(
                    log_time=self.t0_ns, create_time=self.t0_ns, name=name, media_type=media_type, data=bytes(data)
                )
            except RuntimeError as exc:
                raise _os_error(exc, self._part) from None
