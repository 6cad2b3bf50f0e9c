"""A :class:`~.mcap_log.RunLogger` in a child process, so that a run does not wait for MCAP encoding.

The mcap writer is pure Python: about 5 µs per message, 15 000 ``/state`` messages in a 15 s run at
1 kHz. :class:`LoggerProcess` forks a child that owns the RunLogger; the run's process sends it whole
blocks (columns of BLOCK_STEPS = 250 rows, one pipe message each) and goes on stepping while the child encodes, indexes
and compresses on the other core. The file is byte-for-byte the one an in-process RunLogger writes
(``tests/test_runlog.py``).

Failure behaviour:

- The child ignores SIGINT and SIGTERM: a Ctrl-C reaches the whole process group, and the run's
  process is the one that decides (it hands over what it has, then closes the log).
- If the run's process dies (even SIGKILL), the pipe closes and the child finishes the file itself:
  ``run.mcap`` is then complete up to the last block received.
- An error in the child (disk full, a bad log time) comes back as the same exception at the next call.
- The run does not wait for the child to start (it imports mcap and protobuf and builds the logger: ~50 ms):
  the parent creates the ``.part`` file first, so a folder that cannot be written fails at once, as in
  process; the child's "ready" is read with its first report, at the next flush or at close.
- Where ``fork`` is not available, the run sink writes the MCAP in its own process (a RunLogger) instead.
"""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.util as mp_util
import os
import signal
from pathlib import Path
from typing import Any

from .interrupts import GUARD

__all__ = ["LoggerProcess"]


def _serve(conn: Any, parent_end: Any, path: Path) -> None:
    """The child: import the logger, wait for ``open``, build it, then run the calls that arrive until ``close`` or
    the pipe's end (which, before ``open``, leaves no file)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    parent_end.close()  # the fork copied it: held open here, the pipe would never end when the parent dies
    failed: BaseException | None = None
    try:
        from .mcap_log import RunLogger  # at once, while the run's process sets up its run
    except BaseException as exc:  # noqa: BLE001 (reported when the parent opens the log)
        failed = exc
    try:
        what, kwargs = conn.recv()
    except Exception:  # noqa: BLE001 (EOF: the sink was dropped before its run started)
        return
    if what != "open":
        return
    try:
        if failed is not None:
            raise failed
        log = RunLogger(path, handle_signals=False, **kwargs)
    except BaseException as exc:  # noqa: BLE001 (reported to the parent, which raises it)
        part = path.with_name(path.name + ".part")
        if part.exists() and part.stat().st_size == 0:
            part.unlink()  # the parent's empty .part: nothing of a log that never began stays (the parent may be gone)
        _tell(conn, ("error", exc))
        return
    _tell(conn, ("ready", None))
    try:
        while True:
            try:
                calls = conn.recv()
            except Exception:  # noqa: BLE001 (EOF: the run's process is gone) finish what was received
                return
            try:
                for name, args in calls:
                    if name == "close":
                        log.close()
                        _tell(conn, ("closed", None))
                        return
                    getattr(log, name)(*args)
            except BaseException as exc:  # noqa: BLE001
                _tell(conn, ("error", exc))
                return
    finally:
        log.close()


def _tell(conn: Any, message: tuple) -> None:
    """Report to the parent; a parent that is gone (killed) hears nothing, and the child goes on with what it
    received: the calls already in the pipe are still read, and the file is finished."""
    try:
        conn.send(message)
    except OSError:
        pass


_CLOSED_WRITERS: list[Any] = []  # writer processes whose log is closed, not joined yet (they exit on their own)


def _join_closed_writers() -> None:
    """Join the writers whose log is closed. Run before every fork of this process: a child forked while one is
    still listed as a child of this process would inherit it, and multiprocessing would try to join it at that
    child's exit ("can only join a child process")."""
    while _CLOSED_WRITERS:
        _CLOSED_WRITERS.pop().join()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(before=_join_closed_writers)


class LoggerProcess:
    """The RunLogger methods the run sink uses, carried out in a forked child (same arguments).

    Calls are queued and sent by :meth:`flush` as one pipe message (the pipe's buffer gives back-pressure if
    the child falls behind); :meth:`close` sends the rest and waits until the file is finished and renamed.
    Like an in-process RunLogger (``handle_signals``), it installs :data:`~.interrupts.GUARD` while open, so
    SIGTERM in the run's process becomes an exception that closes the log; a send is never cut in half (a
    child that stopped reading would therefore hold a Ctrl-C until it reads again).
    """

    def __init__(self, path: str | os.PathLike[str], *, handle_signals: bool = True, deferred: bool = False,
                 **kwargs: Any) -> None:  # fmt: skip
        """Fork the child; open the log with ``kwargs`` at once unless ``deferred`` (then :meth:`open` later).
        A relative ``path`` is taken in the working directory of now, for the child and this process alike."""
        self.path = Path(path).absolute()
        self._part = self.path.with_name(self.path.name + ".part")
        self._handle_signals = handle_signals
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, self._conn, self.path), name="spacerobot-mcap")
        self._proc.start()
        child.close()
        # Before multiprocessing joins its children at exit, the pipe is closed: a child still waiting for
        # "open" (its sink never started) or for calls then ends, so the interpreter never waits on it.
        mp_util.Finalize(self, self._conn.close, exitpriority=10)
        self._opened = False
        self._closed = False
        self._pending: list[tuple[str, tuple]] = []
        self._ready = False  # the child's "ready" not read yet (it comes before any other report)
        self._guarded = False
        if not deferred:
            self.open(**kwargs)

    def open(self, **kwargs: Any) -> None:
        """Start the log: the child builds ``RunLogger(path, **kwargs)`` (the run does not wait for it).

        The fork is best done before the run allocates its buffers (the run sink forks when it is made): pages
        the parent writes after a fork are copied, which costs a late fork ~0.1 s over a 15 s run.
        """
        if self._opened or self._closed:
            raise ValueError("the logger is already open or closed")
        open(self._part, "wb").close()  # a folder that cannot be written fails here, at once
        self._opened = True
        self._guarded = self._handle_signals and GUARD.acquire()
        self._send(("open", kwargs))

    def discard(self) -> None:
        """Let the child go without a file (a sink whose run never started). Idempotent."""
        if not self._opened and not self._closed:
            self._closed = True
            self._conn.close()
            self._proc.join()

    def _release(self) -> None:
        if self._guarded:
            self._guarded = False
            GUARD.release()

    def _died(self) -> RuntimeError:
        self._closed = True
        self._proc.join()
        self._conn.close()
        self._release()
        left = f"; {self._part.name} holds what it wrote" if self._part.exists() else ""
        return RuntimeError(f"the MCAP writer process died (exit code {self._proc.exitcode}){left}")

    def _expect(self, what: str) -> None:
        if not self._ready and what != "ready":
            self._expect("ready")
        try:
            kind, value = self._conn.recv()
        except (EOFError, OSError):
            raise self._died() from None
        if kind == "error":  # the child has closed the file on its way out
            self._closed = True
            self._proc.join()
            self._conn.close()
            self._release()
            if not self._ready and self._part.exists() and self._part.stat().st_size == 0:
                self._part.unlink()  # the logger was never built: leave nothing behind
            raise value
        if kind != what:
            raise RuntimeError(f"the MCAP writer process sent {kind!r}, expected {what!r}")
        if kind == "ready":
            self._ready = True

    def _call(self, name: str, *args: Any) -> None:
        if not self._opened:
            raise ValueError(f"{name} before the logger was opened")
        if self._closed:
            raise ValueError(f"{name} after the logger was closed")
        self._pending.append((name, args))

    def _send(self, calls: Any) -> None:
        try:
            with GUARD.critical():  # a Ctrl-C must not cut a pipe message in half
                self._conn.send(calls)
        except OSError:  # BrokenPipeError, ConnectionResetError: an error report may be waiting
            if self._conn.poll():
                self._expect("ok")
            raise self._died() from None

    def flush(self) -> None:
        """Send the calls made since the last flush, as one pipe message (the run sink flushes per block)."""
        if self._closed or not self._opened:
            raise ValueError("flush on a logger that is not open")
        while self._conn.poll():  # the child speaks once when ready, then only to report an error
            self._expect("ok" if self._ready else "ready")
        if self._pending:
            calls, self._pending = [*self._pending, ("flush", ())], []  # the child writes them in log-time order
            self._send(calls)

    def write_states(self, t_ns, columns, key: str = "state") -> None:
        self._call("write_states", list(t_ns), dict(columns), key)

    def write_block(self, k0: int, k1: int, rows) -> None:
        self._call("write_block", k0, k1, rows)  # the rows are views: flush() sends them before they can change

    def write_tf_poses(self, t_ns: int, pos, quat) -> None:
        self._call("write_tf_poses", t_ns, pos, quat)

    def log(self, t_ns: int, level: str, message: str) -> None:
        self._call("log", t_ns, level, message)

    def write_video(self, t_ns: int, annexb: bytes) -> None:
        self._call("write_video", t_ns, bytes(annexb))

    def attach(self, name: str, media_type: str, data: bytes) -> None:
        self._call("attach", name, media_type, bytes(data))

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        """Finish the file in the child and wait until it is renamed; raises if it could not be finished.
        Idempotent."""
        if self._closed:
            return
        if not self._opened:
            self.discard()
            return
        calls, self._pending = [*self._pending, ("close", ())], []
        self._send(calls)
        self._expect("closed")  # said once the file is finished and renamed
        self._closed = True
        self._conn.close()
        self._release()
        # Not joined now: the child exits after "closed", and the kernel's teardown of its copy of this process's
        # memory takes ~10 ms, which a run need not wait for. It is joined before the next fork of this process
        # (_join_closed_writers), or by multiprocessing at exit.
        _CLOSED_WRITERS.append(self._proc)
        if not self.path.exists():
            raise RuntimeError(f"the MCAP writer process did not finish {self.path}")
