"""Sinks: what the run loop feeds with recorded rows as they become final (MCAP, video, progress).

A sink computes nothing about the run: it is handed blocks of the :class:`~spacerobot_mj.core.trajectory.Trajectory`.
Any object with these methods is a sink (:class:`Sink`); ``live`` sinks also get the plant after every step
(video frames from the live MuJoCo state).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from .trajectory import Trajectory

__all__ = ["RunInfo", "Sink", "Progress"]


@dataclass
class RunInfo:
    """What a sink may want to know before the first row: the scenario, the controller's label, the seed, the
    believed and true parameter sets, the compiled MjModel (None when a saved run is replayed) and provenance."""

    scenario: Any
    controller: str
    seed: int
    belief: Any
    truth: Any
    model: Any = None
    provenance: dict = field(default_factory=dict)
    n_steps: int = 0


@runtime_checkable
class Sink(Protocol):
    """``start`` once, ``block(traj, k0, k1)`` with the final rows [k0, k1) every block and at the end however the
    run ends, ``close(traj, status)`` once. Optional: ``live = True`` and ``step(plant, k)`` after every step.
    ``traj.events`` [(t [s], level, text)] grows as the events happen: a block sees those up to its rows."""

    def start(self, info: RunInfo) -> None: ...

    def block(self, traj: Trajectory, k0: int, k1: int) -> None: ...

    def close(self, traj: Trajectory, status: str) -> None: ...


class Progress:
    """A one-line progress bar on stderr: redrawn on a terminal, a line every 10 % otherwise."""

    def __init__(self, label: str, stream: Any = None):
        self.label = label
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.last = -1

    def start(self, info: RunInfo) -> None:
        self.n = max(info.n_steps, 1)
        self.t0 = time.perf_counter()

    def block(self, traj: Trajectory, k0: int, k1: int) -> None:
        pct = (100 * k1) // self.n
        step = 1 if self.tty else 10
        if pct // step == self.last // step:
            return
        self.last = pct
        if self.tty:
            bar = "#" * (pct // 4)
            print(f"\r{self.label} [{bar:<25}] {pct:3d}%", end="", file=self.stream, flush=True)
        else:
            print(f"{self.label}: {pct}% ({time.perf_counter() - self.t0:.1f} s)", file=self.stream, flush=True)

    def close(self, traj: Trajectory, status: str) -> None:
        if self.tty and self.last >= 0:
            print(file=self.stream)
