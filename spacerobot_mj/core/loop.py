"""The run loop: :func:`run` steps an :class:`~.episode.Episode` to its end, with the controller's own law.

``run(scenario, controller)`` builds the run (the plant, the controller: any object with ``compute(obs, ref)``,
or a name, ``file.py:Name``, ``package.module:Name``; the reference; the recording; the sinks) and steps it to
the end or to a failure; its :class:`~.episode.RunResult` carries the trajectory, the metrics.json dictionary and
the status (:mod:`.episode`). Ctrl-C ends the run as ``interrupted``, closes its files, and raises
:class:`~.episode.RunInterrupted` (a ``KeyboardInterrupt``, holding the result): a loop of runs stops.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from .episode import Episode, RunInterrupted, RunResult, build_controller
from .scenario import Scenario
from .sinks import Sink

__all__ = ["Episode", "RunInterrupted", "RunResult", "build_controller", "run"]


def run(scenario: Scenario, controller: Any = None, seed: int | None = None, sinks: Iterable[Sink] = (),
        options: Mapping[str, Any] | None = None, debug: bool = False, allow_code: bool = False
        ) -> RunResult:  # fmt: skip
    """Run ``scenario`` with ``controller`` to the end (or to a failure); see the module docstring. A controller's
    exception ends the run as ``controller_error`` (its traceback on ``RunResult.traceback``); with ``debug`` it
    propagates instead, once the run's files are closed. ``allow_code``: the scenario may name a controller file
    or module (its code runs: :func:`~.episode.build_controller`).

    Raises :class:`~spacerobot_mj.controllers.ControllerError` (before any step) if the controller cannot be built,
    :class:`~.episode.RunInterrupted` on Ctrl-C (after the run's files are closed).
    """
    episode = Episode(scenario, controller, seed, sinks, options, debug, allow_code)
    while episode.step():
        pass
    assert episode.result is not None
    return episode.result
