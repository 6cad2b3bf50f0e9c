"""Pacing: a run at ``factor`` x real time, for watching it live.

:class:`Pacer` is a sink of the run loop (:class:`spacerobot_mj.core.sinks.Sink`, ``live``): after control step k
it sleeps until ``(k + 1) * dt / factor`` of wall time has passed since step 0. It only sleeps: the run computes
the same numbers, paced or not. The schedule is absolute, so a late step (a busy machine, a block's messages being
built) is made up by the next ones sleeping less, and the run ends on time unless it cannot keep up at all.

With a live view the pacer has a *lead*: the view shows the run one block behind (:data:`~.run_sink.LIVE_LAG_STEPS`),
so the first ``lead_s`` of simulated time run unpaced and step k is due at ``(k + 1) * dt - lead_s``: the viewer's
clock then follows the wall clock from its first message, and the last block, played out at the pace after the last
step, ends the run at simulated time / factor after step 0, not a block later.
"""

from __future__ import annotations

import time
from typing import Any

__all__ = ["MIN_SLEEP_S", "Pacer"]

MIN_SLEEP_S = 0.002  # sleep only when this far ahead [s]: fewer, longer sleeps; the clock stays absolute


class Pacer:
    """Paces the run loop to ``factor`` x real time (a sink; see the module docstring).

    Args:
        factor: simulated seconds per wall-clock second (> 0; 1.0 is real time).
        lead_s: simulated time [s] run unpaced at the start (a live view's lag; 0: none).
    """

    live = True  # step() after every control step

    def __init__(self, factor: float, lead_s: float = 0.0) -> None:
        if not factor > 0.0:
            raise ValueError(f"pacing factor must be > 0, got {factor!r}")
        if not lead_s >= 0.0:
            raise ValueError(f"pacing lead must be >= 0 s, got {lead_s!r}")
        self.factor = float(factor)
        self.lead_s = float(lead_s)
        self.dt = 0.0
        self._wall0: float | None = None

    def start(self, info: Any) -> None:
        self.dt = info.scenario.control_dt_s
        self._wall0 = None  # the clock starts at the first step: the start-up (model, files, a client) is not paced

    def step(self, plant: Any, k: int) -> None:
        """After step k the state is that of step k + 1: wait until its simulated time is due."""
        self.wait((k + 1) * self.dt)

    def wait(self, t_s: float) -> None:
        """Sleep until simulated time ``t_s`` [s] is due on the wall clock (``lead_s`` early)."""
        now = time.perf_counter()
        if self._wall0 is None:
            self._wall0 = now - t_s / self.factor
            return
        ahead = self._wall0 + (t_s - self.lead_s) / self.factor - now
        if ahead >= MIN_SLEEP_S:
            time.sleep(ahead)

    def block(self, traj: Any, k0: int, k1: int) -> None:
        pass

    def close(self, traj: Any, status: str) -> None:
        pass
