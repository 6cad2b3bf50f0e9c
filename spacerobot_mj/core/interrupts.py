"""Ctrl-C and SIGTERM that cannot tear a log record in half.

Python raises ``KeyboardInterrupt`` between any two bytecodes, so a Ctrl-C that lands inside the mcap
writer's ``add_message`` would leave a half-written record in the chunk being built, and the file written
on the way out would have a corrupt chunk. While a :class:`~.mcap_log.RunLogger` is open, :data:`GUARD`
handles SIGINT and SIGTERM: outside a critical section it raises at once (``KeyboardInterrupt``, or
:class:`Terminated` for SIGTERM so that ``with``/``finally`` blocks run instead of the process dying);
inside one (a record being added, the summary being written) it raises when the section ends.

Handlers are only installed from the main thread, and only over the default ones (a program that set its own
SIGINT/SIGTERM handler keeps it); the previous handlers come back when the last logger closes.
"""

from __future__ import annotations

import signal
import threading
from contextlib import contextmanager
from typing import Any

__all__ = ["GUARD", "SignalGuard", "Terminated"]

_DEFAULTS = {signal.SIGINT: signal.default_int_handler, signal.SIGTERM: signal.SIG_DFL}


class Terminated(SystemExit):
    """SIGTERM received while a log was open; exit status 128 + 15 = 143, like a process killed by SIGTERM."""


def _raise_for(signum: int) -> None:
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(128 + signum)


class SignalGuard:
    """Defers SIGINT/SIGTERM while ``busy``; shared by every open logger of the process."""

    def __init__(self) -> None:
        self.busy = False
        self.pending: int | None = None
        self._users = 0
        self._saved: dict[int, Any] = {}

    def acquire(self) -> bool:
        """Install the handlers (main thread only; first user); returns whether this caller is guarded."""
        if threading.current_thread() is not threading.main_thread():
            return False
        if self._users == 0:
            for sig, default in _DEFAULTS.items():
                if signal.getsignal(sig) is default:
                    self._saved[sig] = signal.signal(sig, self._handle)
        self._users += 1
        return True

    def release(self) -> None:
        """Undo one :meth:`acquire`; the last user restores the previous handlers."""
        self._users -= 1
        if self._users == 0:
            for sig, old in self._saved.items():
                signal.signal(sig, old)
            self._saved.clear()

    def _handle(self, signum: int, frame: Any) -> None:
        if self.busy:
            self.pending = signum
        else:
            _raise_for(signum)

    def raise_pending(self) -> None:
        """Raise the signal deferred during the last critical section, if any."""
        if self.pending is not None:
            signum, self.pending = self.pending, None
            _raise_for(signum)

    @contextmanager
    def critical(self):
        """A section that a signal must not interrupt (its signal is raised on exit)."""
        outer = self.busy
        self.busy = True
        try:
            yield
        finally:
            self.busy = outer
        if not outer:
            self.raise_pending()


GUARD = SignalGuard()
