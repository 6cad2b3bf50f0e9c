"""A run into a folder: the MCAP and video written by the sinks as the run goes, then scenario.toml,
trajectory.npz, metrics.json and the plots (:func:`~.rundir.write_run_files`), all in the run's own process.
The CLI's ``run``, ``compare`` and ``report`` and the study's reruns use it."""

from __future__ import annotations

import traceback
from pathlib import Path

from ..core.errors import OutputError
from ..core.loop import RunInterrupted, RunResult, build_controller, run
from .progress import RunProgress
from .rundir import write_error_txt, write_run_files

__all__ = ["RunOutputError", "run_to_dir"]


def run_to_dir(scenario, controller=None, seed=None, out: Path | None = None, mcap: bool = True, video: bool = False,
               camera: str = "tracking", progress: bool = True, options=None, label: str = "", debug: bool = False,
               allow_code: bool = False, live=None, realtime: float = 0.0, live_wait: bool = False
               ) -> RunResult:  # fmt: skip
    """Run a scenario with the MCAP and video written live (the sinks) and its files into ``out`` (if given);
    returns the :class:`~spacerobot_mj.core.loop.RunResult`. ``label`` prefixes the progress line (e.g. "run 3/21").
    What ended the run early, with its whole traceback, is ``out/error.txt`` (a controller's exception, a bug of a
    sink or of the testbed); ``debug`` lets a controller's exception propagate (``--debug``); ``allow_code``: the
    scenario may name a controller file or module, whose code then runs (``--allow-code``). ``live``: a
    :class:`~.live.LiveView` fed by the run's log (with or without ``out``); ``realtime``: pace the run to this
    factor of real time (0: unpaced); ``live_wait``: wait for the view's first client before the first step."""
    loaded = build_controller(scenario, controller, options, allow_code)  # bad input fails before any file is written
    name = f"{scenario.name}/{loaded.name}"
    sinks: list = [RunProgress(f"{label} {name}" if label else name)] if progress else []
    if out is None:
        mcap = video = False
    if mcap or video or live is not None or realtime > 0:
        from . import make_sinks

        sinks.extend(make_sinks(out, scenario, mcap=mcap, video=video, camera=camera, live=live, realtime=realtime,
                                live_wait=live_wait))  # fmt: skip
    try:
        result = run(scenario, loaded, seed, sinks=sinks, debug=debug)
    except RunInterrupted as exc:  # Ctrl-C: the run's files are closed; its numbers and channels are kept too
        if out is not None:
            write_run_files(exc.result, out)
        raise
    except BaseException as exc:  # a controller's exception under --debug, or a bug: the traceback is kept
        if out is not None:
            write_error_txt(out, "".join(traceback.format_exception(exc)))
        raise
    if out is not None:
        if result.traceback:
            write_error_txt(out, result.traceback)
        errors = [*result.output_errors, *write_run_files(result, out)]
        if errors:
            raise RunOutputError(result, errors)
    return result


class RunOutputError(OutputError):
    """A run finished (``result``) but some of its files could not be written (``errors``, the first named); every
    other file was written."""

    def __init__(self, result: RunResult, errors: list[OutputError]):
        super().__init__(errors[0].path, errors[0].reason)
        self.result, self.errors = result, errors
