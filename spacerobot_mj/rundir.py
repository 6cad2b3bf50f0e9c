"""A run into a directory: the MCAP and video written live by the sinks, then the run's files (the CLI's
``run``, ``compare`` and ``report`` use it): scenario.toml, trajectory.npz, metrics.json, then the plots, all in
the run's own process (:func:`~spacerobot_mj.artifacts.write_run_files`).
"""

from __future__ import annotations

from pathlib import Path

from .artifacts import write_run_files
from .loop import RunResult, build_controller, run
from .sinks import Progress

__all__ = ["run_to_dir"]


def run_to_dir(scenario, controller=None, seed=None, out: Path | None = None, mcap: bool = True, video: bool = False,
               camera: str = "tracking", progress: bool = True, options=None, label: str = ""
               ) -> RunResult:  # fmt: skip
    """Run a scenario with the MCAP and video written live (the sinks) and its files into ``out`` (if given);
    returns the :class:`~spacerobot_mj.loop.RunResult`. ``label`` prefixes the progress line (e.g. "run 3/21")."""
    loaded = build_controller(scenario, controller, options)  # bad input fails before any file is written
    name = f"{scenario.name}/{loaded.name}"
    sinks: list = [Progress(f"{label} {name}" if label else name)] if progress else []
    if out is not None and (mcap or video):
        from .runlog import make_sinks

        sinks.extend(make_sinks(out, scenario, mcap=mcap, video=video, camera=camera))
    result = run(scenario, loaded, seed, sinks=sinks)
    if out is not None:
        write_run_files(result, out)
    return result
