"""Sinks: what the run loop feeds with recorded rows as they become final (MCAP, video, progress: ``output/``).

A sink computes nothing about the run: it is handed blocks of the :class:`~spacerobot_mj.core.trajectory.Trajectory`.
Any object with these methods is a sink (:class:`Sink`); ``live`` sinks also get the plant after every step
(video frames from the live MuJoCo state).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from .trajectory import Trajectory

__all__ = ["RunInfo", "Sink"]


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
