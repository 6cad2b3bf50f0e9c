"""Progress lines on stderr: a run's (:class:`RunProgress`, a sink) and a study's (:class:`StudyProgress`: runs
done, failures, rate and ETA). On a terminal the line is redrawn in place; otherwise (a log file, CI) a run prints
a line each tenth, and a study at its start, at its first row (the first rate and ETA), each tenth, and at least
every :data:`LOG_EVERY_S` seconds in between (a million-run study's tenth may be hours away)."""

from __future__ import annotations

import sys
import time
from typing import Any

__all__ = ["RunProgress", "StudyProgress"]

WIDTH = 25  # characters of a study's bar
LOG_EVERY_S = 60.0  # off a terminal, a study's line at least this often (while rows arrive)


class _Line:
    """Where a progress line goes and when it is drawn: every change on a terminal, every tenth otherwise."""

    def __init__(self, stream: Any = None, enabled: bool = True):
        self.stream = stream or sys.stderr
        self.enabled = enabled
        self.tty = enabled and bool(getattr(self.stream, "isatty", lambda: False)())
        self.drawn = False

    def draw(self, text: str) -> None:
        if self.enabled:
            print(f"\r{text}" if self.tty else text, end="" if self.tty else "\n", file=self.stream, flush=True)
            self.drawn = True

    def close(self) -> None:
        if self.tty and self.drawn:
            print(file=self.stream, flush=True)


class RunProgress:
    """A run's progress bar (a sink): percent of its steps, and its elapsed time off a terminal."""

    def __init__(self, label: str, stream: Any = None):
        self.label = label
        self._line = _Line(stream)
        self.last = -1

    def start(self, info: Any) -> None:
        self.n = max(info.n_steps, 1)
        self.t0 = time.perf_counter()

    def block(self, traj: Any, k0: int, k1: int) -> None:
        pct = (100 * k1) // self.n
        step = 1 if self._line.tty else 10
        if pct // step == self.last // step:
            return
        self.last = pct
        if self._line.tty:
            self._line.draw(f"{self.label} [{'#' * (pct // 4):<25}] {pct:3d}%")
        else:
            self._line.draw(f"{self.label}: {pct}% ({time.perf_counter() - self.t0:.1f} s)")

    def close(self, traj: Any, status: str) -> None:
        self._line.close()


def _dur(s: float) -> str:
    s = max(0, int(round(s)))
    return f"{s // 3600}h{s % 3600 // 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"


class StudyProgress:
    """A study's progress: finished rows of this execution (rows stored earlier count as done, not in the rate)."""

    def __init__(self, total: int, already: int, failed_already: int = 0, stream: Any = None, enabled: bool = True,
                 spec_missed_already: int = 0):  # fmt: skip
        self.total, self.done, self.failed = total, already, failed_already
        self.spec_missed = spec_missed_already
        self.new = 0
        self.t0 = time.perf_counter()
        self._line = _Line(stream, enabled)
        self.every = max(1, (total - already) // 10)
        self.last_draw = self.t0
        if not self._line.tty and total > already:
            self._line.draw(self.line())  # the study has started: the counts it starts from

    def line(self) -> str:
        el = time.perf_counter() - self.t0
        rate = self.new / el * 60 if el > 0 and self.new else 0.0
        left = self.total - self.done
        eta = _dur(left / rate * 60) if rate > 0 else "?"
        fill = WIDTH * self.done // max(1, self.total)
        return (f"[{'#' * fill:<{WIDTH}}] {self.done}/{self.total} runs, {self.failed} failed, "
                f"{self.spec_missed} missed the spec, {rate:.0f} runs/min, elapsed {_dur(el)}, ETA {eta}")  # fmt: skip

    def update(self, success: bool, spec_met: bool = True) -> None:
        self.done += 1
        self.new += 1
        self.failed += 0 if success else 1
        self.spec_missed += 0 if spec_met else 1
        now = time.perf_counter()
        due = self.new == 1 or self.new % self.every == 0 or self.done == self.total
        if self._line.tty or due or now - self.last_draw >= LOG_EVERY_S:
            self._line.draw(self.line())
            self.last_draw = now

    def close(self) -> None:
        self._line.close()
