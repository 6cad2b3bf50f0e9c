"""A run into a directory: the MCAP and video written live by the sinks, then the run's files (the CLI's
``run``, ``compare`` and ``report`` use it).

The plots are drawn by a forked child (:class:`PlotProcess`) started with the run: while the run simulates, a
thread of it, niced, imports matplotlib and builds the figures (:class:`~spacerobot_mj.plots.RunFigures`: axes,
text, stage markers, drawn once); it gets the recorded channels as soon as the last row is final (a sink,
closed before the MCAP sink) and puts them into the figures in two processes (it forks once, then) at the
ordinary priority, while the MCAP writer finishes its file and this process computes the metrics and saves
trajectory.npz. metrics.json is written before the plots and rewritten with ``complete: false`` if they fail
(:func:`~spacerobot_mj.artifacts.write_run_files`).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import pickle
import signal
import threading
from pathlib import Path
from typing import Any

from .artifacts import write_run_files
from .loop import RunResult, build_controller, run
from .sinks import Progress

__all__ = ["PlotProcess", "run_to_dir"]

#: the channels the figures read (plots.plot_run), sent to the plot process
PLOTTED = ("t", "X", "X_d", "controller.X_c", "F_yd", "F_meas", "F_virtual", "F_friction_target", "engaged", "tau")


#: the figures (plots.FIGURES) each plot process draws: two processes, about the same work each
SHARES = (("pose", "force"), ("errors", "torques"))
PLOT_NICENESS = 10  # the nice increment of the plot process's preparing thread
PREPARE_ORDER = ("pose", "errors", "force", "torques")  # one of each share first


class _Prepared:
    """The figures a plot process builds while the run simulates, one by one (:data:`PREPARE_ORDER`) in a thread
    of its own that is niced (on Linux a thread's nice value is its own): the import and the building must not
    slow the simulation they overlap, but the drawing after it, in the process's main thread, must not wait
    behind other work (an unprivileged process can never lower its nice value again). When the channels arrive
    the thread stops after the figure it is building; what it had not built yet is built then, unprepared."""

    def __init__(self, layout: tuple) -> None:
        self.layout, self.error = layout, ""
        self.figures: dict[str, Any] = {}
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._build, name="spacerobot-plots-prepare", daemon=True)
        self.thread.start()

    def _build(self) -> None:
        try:
            os.nice(PLOT_NICENESS)
            from . import plots  # noqa: F401 (the slow import, done once, while the run simulates)

            for name in PREPARE_ORDER:
                if self.stop.is_set():
                    return
                self.figures[name] = self._figure(name, prepare=True)
        except BaseException as exc:  # noqa: BLE001 (the figure is built again when drawn, and fails there)
            self.error = f"{type(exc).__name__}: {exc}"  # what went wrong ahead of the data (read by tests/test_ux.py)

    def finish(self) -> None:
        """Stop preparing (after the figure being built) and wait for the thread."""
        self.stop.set()
        self.thread.join()

    def _figure(self, name: str, prepare: bool):
        from .plots import RunFigures

        title, stage_times, stage_names, t_end = self.layout
        return RunFigures(title, stage_times, stage_names, t_end, only=(name,), prepare=prepare)

    def save(self, channels: dict, out_dir: Path, only: tuple[str, ...]) -> list[Path]:
        self.finish()
        paths: list[Path] = []
        for name in only:
            figure = self.figures.pop(name, None) or self._figure(name, prepare=False)
            paths += figure.save(channels, out_dir)
        return paths


def _draw(prepared: _Prepared, job: tuple, only: tuple[str, ...]) -> tuple[str, Any]:
    try:
        channels, out_dir = job
        return "ok", prepared.save(channels, out_dir, only)
    except BaseException as exc:  # noqa: BLE001 (reported to the run's process, which raises it)
        return "error", f"{type(exc).__name__}: {exc}"


def _serve(conn: Any, parent_end: Any, layout: tuple) -> None:
    """The plot process: prepare the figures (:class:`_Prepared`, while the run simulates), wait for the job,
    then fork once so that the two :data:`SHARES` are drawn side by side (the fork shares the imported modules,
    the prepared figures and the job)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the run's process decides (and ends this one)
    parent_end.close()
    prepared = _Prepared(layout)
    try:
        job = conn.recv()
    except (EOFError, OSError):
        return
    prepared.finish()  # no thread left running across the fork
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the second share; its result back through the pipe
        os.close(r)
        try:
            with os.fdopen(w, "wb") as f:
                pickle.dump(_draw(prepared, job, SHARES[1]), f)
        finally:
            os._exit(0)
    os.close(w)
    first = _draw(prepared, job, SHARES[0])
    with os.fdopen(r, "rb") as f:
        try:
            second = pickle.load(f)
        except EOFError:
            second = ("error", "the second plot process died")
    os.waitpid(pid, 0)
    bad = [v for k, v in (first, second) if k == "error"]
    conn.send(("error", "; ".join(bad)) if bad else ("ok", [*first[1], *second[1]]))


class PlotProcess:
    """``plots.plot_run`` in a forked child: start it early with the figures' ``title``, stage times [s] and
    names and the planned end ``t_end`` [s] (it imports matplotlib and builds the figures meanwhile),
    :meth:`draw` hands it the channels, :meth:`wait` returns the figures' paths (or raises its error). The child
    draws the figures in two processes (:data:`SHARES`). Without ``fork``, it draws in process."""

    def __init__(self, title: str, stage_times: list[float], stage_names: list[str], t_end: float) -> None:
        self.layout = (title, stage_times, stage_names, t_end)
        self._job: tuple | None = None
        self.sent = False
        self._proc: Any = None
        if "fork" not in mp.get_all_start_methods():
            return
        ctx = mp.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, self._conn, self.layout), name="spacerobot-plots",
                                 daemon=True)  # fmt: skip
        self._proc.start()
        child.close()

    def draw(self, traj, out_dir: Path) -> None:
        self._job = ({k: traj[k] for k in PLOTTED if k in traj}, out_dir)
        self.sent = True
        if self._proc is not None:
            self._conn.send(self._job)

    def wait(self) -> list[Path]:
        if self._proc is None:
            from .plots import plot_run

            channels, out_dir = self._job if self._job else ({}, None)
            title, stage_times, stage_names, _ = self.layout
            return plot_run(channels, out_dir, title, stage_times, stage_names) if self._job else []
        try:
            try:
                kind, value = self._conn.recv()
            except (EOFError, OSError):
                raise RuntimeError(f"the plot process died (exit code {self._proc.exitcode})") from None
        finally:
            self.close()
        if kind == "error":
            raise RuntimeError(f"plotting failed: {value}")
        return value

    def close(self) -> None:
        """End the child (idempotent): after :meth:`wait`, or when the run ends without plots."""
        if self._proc is not None:
            self._conn.close()
            if self._proc.is_alive():
                self._proc.terminate()
            self._proc.join()
            self._proc = None


class PlotSink:
    """A sink that hands the finished trajectory to a :class:`PlotProcess` when the run closes its sinks."""

    def __init__(self, plotter: PlotProcess, out_dir: Path):
        self.plotter, self.out_dir = plotter, out_dir

    def start(self, info) -> None:
        pass

    def block(self, traj, k0: int, k1: int) -> None:
        pass

    def close(self, traj, status: str) -> None:
        if traj.length > 1:
            self.plotter.draw(traj, self.out_dir)


def run_to_dir(scenario, controller=None, seed=None, out: Path | None = None, mcap: bool = True, video: bool = False,
               camera: str = "tracking", progress: bool = True, options=None, label: str = ""
               ) -> RunResult:  # fmt: skip
    """Run a scenario with the MCAP and video written live (the sinks) and its files into ``out`` (if given);
    returns the :class:`~spacerobot_mj.loop.RunResult`. ``label`` prefixes the progress line (e.g. "run 3/21")."""
    loaded = build_controller(scenario, controller, options)  # bad input fails before any file is written
    name = f"{scenario.name}/{loaded.name}"
    sinks: list = [Progress(f"{label} {name}" if label else name)] if progress else []
    plotter = None
    if out is not None:
        stages = scenario.stages
        plotter = PlotProcess(f"{scenario.name} — {loaded.name}", [s.t_start for s in stages],
                              [s.name for s in stages], scenario.duration_s)  # fmt: skip
        sinks.append(PlotSink(plotter, out / "plots"))  # before the MCAP sink: see above
    if out is not None and (mcap or video):
        from .runlog import make_sinks

        sinks.extend(make_sinks(out, scenario, mcap=mcap, video=video, camera=camera))
    try:
        result = run(scenario, loaded, seed, sinks=sinks)
        if out is not None:
            write_run_files(result, out, plotter=plotter)
    finally:
        if plotter is not None:
            plotter.close()
    return result
