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

A fork shares the run's memory with the child, so every page the run's process writes afterwards is copied
first: ~7 800 minor faults, ~25 ms of a 5.1 run. A process that writes a second log therefore also starts a
**spare writer**: a fresh interpreter (not a fork: it shares neither this process's memory nor its file
descriptors, only its socket), which writes the third log and every one after it, one after another, and
waits between them. It is taken only once it has said it is ready (it imports mcap and protobuf: ~0.25 s); one
that died or failed is dropped, and a process forked from this one has none. It ends when this process ends.
"""

from __future__ import annotations

import atexit
import json
import multiprocessing as mp
import multiprocessing.util as mp_util
import os
import signal
import socket
import subprocess
import sys
import threading
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from .interrupts import GUARD

__all__ = ["LoggerProcess"]


def _serve(conn: Any, parent_end: Any) -> None:
    """The forked child: import the logger, wait for ``open``, then write that one log (:func:`_one_log`); the pipe's
    end before ``open`` (the sink was dropped before its run started) leaves no file."""
    _ignore_signals()
    parent_end.close()  # the fork copied it: held open here, the pipe would never end when the parent dies
    logger: Any
    try:
        from .mcap_log import RunLogger  # at once, while the run's process sets up its run

        logger = RunLogger
    except BaseException as exc:  # noqa: BLE001 (reported when the parent opens the log)
        logger = exc
    try:
        what, (path, kwargs) = conn.recv()
    except Exception:  # noqa: BLE001 (EOF: the sink was dropped before its run started)
        return
    if what == "open":
        _one_log(conn, Path(path), kwargs, logger)


def _serve_spare(fd: int) -> None:
    """The spare writer (a fresh interpreter, :class:`_Spare`): import the logger, say ``idle``, then write the logs
    that arrive one after another, saying ``idle`` after each; end at the socket's end or after a failed log."""
    _ignore_signals()
    conn = Connection(fd)
    from .mcap_log import RunLogger

    while _tell(conn, ("idle", None)):
        try:
            what, (path, kwargs) = conn.recv()
        except Exception:  # noqa: BLE001 (EOF: the process it wrote for has ended)
            return
        if what != "open" or not _one_log(conn, Path(path), kwargs, RunLogger):
            return


def _ignore_signals() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


def _one_log(conn: Any, path: Path, kwargs: dict, logger: Any) -> bool:
    """Build ``logger(path, **kwargs)`` (or report the import error it is), then run the calls that arrive until
    ``close`` or the pipe's end (then the file is finished with what was received). True if closed as asked."""
    try:
        if isinstance(logger, BaseException):
            raise logger
        log = logger(path, handle_signals=False, **kwargs)
    except BaseException as exc:  # noqa: BLE001 (reported to the parent, which raises it)
        part = path.with_name(path.name + ".part")
        if part.exists() and part.stat().st_size == 0:
            part.unlink()  # the parent's empty .part: nothing of a log that never began stays (the parent may be gone)
        _tell(conn, ("error", exc))
        return False
    _tell(conn, ("ready", None))
    try:
        while True:
            try:
                calls = conn.recv()
            except Exception:  # noqa: BLE001 (EOF: the run's process is gone) finish what was received
                return False
            try:
                for name, args in calls:
                    if name == "close":
                        log.close()
                        return _tell(conn, ("closed", None))
                    getattr(log, name)(*args)
            except BaseException as exc:  # noqa: BLE001
                _tell(conn, ("error", exc))
                return False
    finally:
        log.close()


def _tell(conn: Any, message: tuple) -> bool:
    """Report to the parent (True if sent); a parent that is gone (killed) hears nothing, and the child goes on with
    what it received: the calls already in the pipe are still read, and the file is finished."""
    try:
        conn.send(message)
    except OSError:
        return False
    return True


#: the spare's program, run isolated (python -I: no working directory, no PYTHON* variables on its path) with this
#: process's import path, so that it imports the same spacerobot_mj, mcap and protobuf as this process. The
#: package is entered without its __init__ (a bare module on the package's folder): a writer needs only runlog,
#: not the controllers and numba that __init__ imports (0.6 -> 0.37 s to start, ~60 MB less).
_SPARE_MAIN = (
    "import json, sys, types; sys.path[:0] = json.loads(sys.argv[2]); "
    "pkg = types.ModuleType('spacerobot_mj'); pkg.__path__ = [sys.argv[3]]; sys.modules['spacerobot_mj'] = pkg; "
    "from spacerobot_mj.runlog.process import _serve_spare; _serve_spare(int(sys.argv[1]))"
)


class _Spare:
    """The spare writer: a fresh interpreter running :func:`_serve_spare`, this process's end of its socket, and
    whether it has said ``idle`` (it is taken only then)."""

    def __init__(self) -> None:
        mine, theirs = socket.socketpair()
        package = Path(__file__).resolve().parents[1]  # this spacerobot_mj
        path = [str(package.parent), *(os.path.abspath(p) for p in sys.path)]
        try:
            self.popen = subprocess.Popen(
                [sys.executable, "-I", "-c", _SPARE_MAIN, str(theirs.fileno()), json.dumps(path), str(package)],
                pass_fds=(theirs.fileno(),),  # nothing else of this process's: close_fds
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
                cwd="/",
            )
        finally:
            theirs.close()
        self.conn = Connection(mine.detach())
        self.proc = _PopenAsProcess(self.popen)
        self.idle = False
        self.served = False  # it has been ready and taken at least once

    def ready(self) -> bool:
        """Alive and idle (reads its ``idle`` if it has come; never waits)."""
        if self.popen.poll() is not None:
            return False
        if not self.idle:
            try:
                while self.conn.poll():
                    self.idle = self.conn.recv()[0] == "idle"
            except (EOFError, OSError):
                return False
        return self.idle

    def retire(self) -> None:
        """Let it go: it ends at its socket's end."""
        self.conn.close()


class _PopenAsProcess:
    """The multiprocessing.Process attributes the logger reads, for a subprocess.Popen."""

    def __init__(self, popen: subprocess.Popen) -> None:
        self._popen = popen
        self.pid = popen.pid

    @property
    def exitcode(self) -> int | None:
        return self._popen.poll()

    def join(self) -> None:
        self._popen.wait()


_SPARE: _Spare | None = None  # this process's spare writer while no logger has it
_SPARES: set[_Spare] = set()  # every spare this process started that may still run (for the exit)
_LOGS = [0]  # loggers made in this process (a second one starts the spare)
_NO_SPARES = [False]  # a spare could not be started, or died before it was ready: none again in this process
_LOCK = threading.Lock()  # loggers made in threads take and give back the one spare in turn


def _take_spare() -> _Spare | None:
    """The spare writer if it is ready (it is then this logger's until it is given back), else None."""
    global _SPARE
    with _LOCK:
        spare = _SPARE
        if spare is None or not spare.ready():
            if spare is not None and spare.popen.poll() is not None:  # dead
                _NO_SPARES[0] = _NO_SPARES[0] or not spare.served  # before it was ever ready: do not retry
                spare.retire()
                _SPARES.discard(spare)
                _SPARE = None
            return None
        _SPARE = None
        spare.served = True
        return spare


def _start_spare() -> None:
    """Start the spare writer, if this process has none and may have one (a failure to start turns spares off)."""
    global _SPARE
    with _LOCK:
        if _SPARE is not None or _NO_SPARES[0]:
            return
        try:
            spare = _Spare()
        except OSError:  # no usable interpreter (sys.executable of an embedded host): the forked writers serve
            _NO_SPARES[0] = True
            return
        if not _SPARES:
            atexit.register(_end_spares)
        _SPARES.add(spare)
        _SPARE = spare


def _give_back(spare: _Spare, idle: bool) -> None:
    """A spare whose log is closed (it says ``idle`` again: ``idle`` False) or was never opened (``idle`` True)."""
    global _SPARE
    with _LOCK:
        if _SPARE is None:
            spare.idle = idle
            _SPARE = spare
            return
    spare.retire()  # this process has another by now: this one ends


def _end_spares() -> None:
    """At exit: the spares' sockets close; one still writing a log (its logger was not closed) finishes the file
    before this process ends, as a forked writer is joined; one not ready yet (it holds no log) is stopped."""
    for spare in list(_SPARES):
        spare.conn.close()
        if not spare.served or spare.popen.poll() is not None:
            spare.popen.kill()
        try:
            spare.popen.wait(timeout=60)
        except subprocess.TimeoutExpired:
            spare.popen.kill()
    _SPARES.clear()


def _forget_spare() -> None:
    """In a process forked from this one: the spares are the parent's (their socket ends here are copies)."""
    global _SPARE
    for spare in _SPARES:
        spare.conn.close()
    _SPARES.clear()
    _SPARE = None


_CLOSED_WRITERS: list[Any] = []  # writer processes whose log is closed, not joined yet (they exit on their own)


def _join_closed_writers() -> None:
    """Join the writers whose log is closed. Run before every fork of this process: a child forked while one is
    still listed as a child of this process would inherit it, and multiprocessing would try to join it at that
    child's exit ("can only join a child process")."""
    while _CLOSED_WRITERS:
        _CLOSED_WRITERS.pop().join()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(before=_join_closed_writers, after_in_child=_forget_spare)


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
        self._spare = _take_spare()
        self._proc: Any
        if self._spare is not None:  # a fresh interpreter, ready: no fork
            self._conn, self._proc = self._spare.conn, self._spare.proc
        else:
            ctx = mp.get_context("fork")
            self._conn, child = ctx.Pipe()
            self._proc = ctx.Process(target=_serve, args=(child, self._conn), name="spacerobot-mcap")
            self._proc.start()
            child.close()
            # Before multiprocessing joins its children at exit, the pipe is closed: a child still waiting for
            # "open" (its sink never started) or for calls then ends, so the interpreter never waits on it.
            mp_util.Finalize(self, self._conn.close, exitpriority=10)
            if _LOGS[0] >= 1:  # a second log: more may follow, written by a spare
                _start_spare()
        _LOGS[0] += 1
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
        self._send(("open", (self.path, kwargs)))

    def discard(self) -> None:
        """Let the child go without a file (a sink whose run never started). Idempotent."""
        if not self._opened and not self._closed:
            self._closed = True
            if self._spare is not None:
                _give_back(self._spare, idle=True)  # still idle: the next logger can have it
                return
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
        self._release()
        if self._spare is not None:
            _give_back(self._spare, idle=False)  # it says "idle" again when it is ready for the next
        else:
            self._conn.close()
            # Not joined now: the child exits after "closed", and the kernel's teardown of its copy of this process's
            # memory takes ~10 ms, which a run need not wait for. It is joined before the next fork of this process
            # (_join_closed_writers), or by multiprocessing at exit.
            _CLOSED_WRITERS.append(self._proc)
        if not self.path.exists():
            raise RuntimeError(f"the MCAP writer process did not finish {self.path}")
