"""One run, one control step at a time: observe -> compute -> actuate -> step -> record.

An :class:`Episode` builds the run (the plant of :mod:`spacerobot_mj.sim.plant`, the controller: any object with
``compute(obs, ref)``, or a name, ``file.py:Name``, ``package.module:Name``; the reference; the recording; the
sinks) and stops at step 0, after sensing. Each :meth:`Episode.step` runs one control step and stops after the
next step's sensing; :func:`spacerobot_mj.core.loop.run` is a loop over it. A run always ends with a status:
``ok``; ``force_limit`` (the net contact force above the scenario's force limit for 50 ms); ``diverged`` (MuJoCo's
warnings, persistent saturation, a non-finite torque); ``controller_error`` (the controller raised or returned
something that is not 4 torques); ``interrupted`` (Ctrl-C, SIGTERM, or :meth:`Episode.close` before the end); and
``error`` (a bug of the testbed: the files say so, then it propagates). Its :class:`RunResult` carries the
:class:`~spacerobot_mj.core.trajectory.Trajectory` and the metrics.json dictionary.

Ctrl-C (and SIGTERM, while a log is open: :mod:`.interrupts`) ends the run as ``interrupted``, closes its sinks'
files, and then raises :class:`RunInterrupted` (a ``KeyboardInterrupt``) with the result, so that a loop of runs
stops.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers.interface import Observation, Reference
from ..controllers.loading import ControllerError, LoadedController, check_instance, load_controller, source_of
from ..model.params import RobotParams
from ..sim.plant import ForceLimitError, PhysicsError, Plant
from .errors import OutputError
from .recording import BLOCK_STEPS, ControllerStateError, Recording
from .reference import ReferenceGenerator
from .scenario import Scenario
from .sinks import RunInfo, Sink
from .trajectory import Trajectory

__all__ = ["STATUSES", "STOPPED", "Episode", "RunInterrupted", "RunResult", "build_controller"]

#: every status a run ends with, and what it means (docs/metrics.md's list is generated from it)
STATUSES = {
    "ok": "the run reached its end",
    "force_limit": "the net contact force on the plug stayed above the scenario's `force_limit_n` for 50 ms: the "
    "run stopped there (a jam, a wedge, a crash)",
    "diverged": "MuJoCo warned (NaN/inf or a huge state), the torques stayed saturated for 1 s, or the controller "
    "returned a non-finite torque",
    "controller_error": "the controller raised, or returned something that is not 4 torques",
    "interrupted": "Ctrl-C or SIGTERM (or `Episode.close()` before the end): partial results",
    "error": "a bug of the testbed: the files say so, then its exception propagates",
}
#: the statuses of a run that stopped early for a reason of its own (the CLI's exit 3)
STOPPED = ("force_limit", "diverged", "controller_error")


class _ControllerFault(RuntimeError):
    """The controller raised, or returned something that is not 4 finite-or-not torques."""


@dataclass
class RunResult:
    """A finished run. ``metrics`` is exactly the metrics.json dictionary; ``trajectory`` the recorded channels."""

    scenario: Scenario
    controller: str
    seed: int
    trajectory: Trajectory
    metrics: dict
    status: str
    message: str
    belief: RobotParams
    truth: RobotParams
    #: outputs that failed while the run went on (a sink that could not write: disk full, permission, ...)
    output_errors: list[OutputError] = field(default_factory=list)
    #: the full traceback of what ended the run early (a controller's exception), else None
    traceback: str | None = None

    @property
    def events(self) -> list[tuple[float, str, str]]:
        return self.trajectory.events

    @property
    def wall_time_s(self) -> float:
        return float(self.trajectory.meta.get("wall_time_s", 0.0))

    def save(self, out: Path, mcap: bool = True, video: bool = False, plots: bool = True,
             camera: str = "tracking", overwrite: bool = False) -> Path:  # fmt: skip
        """Write the files the CLI writes into ``out`` (created): metrics.json, scenario.toml, trajectory.npz, plots/
        and (``mcap``) run.mcap replayed from the trajectory, (``video``) video.mp4 rendered from it. A folder that
        holds a run already raises ``OutputExistsError`` (a FileExistsError) unless ``overwrite``, which removes
        that run's files first. The one call of the core into :mod:`spacerobot_mj.output`, imported when made."""
        from ..output.rundir import save_result

        return save_result(self, Path(out), mcap=mcap, video=video, plots=plots, camera=camera, overwrite=overwrite)


class RunInterrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM stopped a run: its files are closed and ``result`` holds what it had (status
    ``interrupted``, ``complete: false``)."""

    def __init__(self, result: RunResult):
        super().__init__(result.message)
        self.result = result


def build_controller(scenario: Scenario, controller: Any = None, options: Mapping[str, Any] | None = None,
                     allow_code: bool = False) -> LoadedController:  # fmt: skip
    """The run's controller: ``controller`` (an object, or a name/spec; default the scenario's), built with the
    scenario's ``[control] options`` when it is the scenario's controller, then ``options`` over them.

    A scenario file is data, not code: a ``file.py:Name`` or ``module:Name`` that the scenario names (not the
    caller) is imported, and so runs, only with ``allow_code`` (``--allow-code``); else a ControllerError says
    which file or module would run. A controller the caller names or passes is the caller's consent; bundled and
    registered names run no code of the scenario's."""
    if isinstance(controller, LoadedController):
        return controller
    if controller is not None and not isinstance(controller, str):
        if options:
            raise ControllerError("options apply to a controller given by name, not to a controller object")
        label = str(getattr(controller, "name", None) or type(controller).__name__)
        check_instance(controller, label)
        truth = bool(getattr(controller, "needs_truth", False))
        return LoadedController(controller, label, truth, source_of(controller, label, None))
    spec = controller or scenario.controller
    if controller is None and ":" in spec and not allow_code:
        where = scenario.resolve_controller(spec).rpartition(":")[0]
        what = f"the code of {Path(where).resolve()}" if where.endswith(".py") else f"the module {where!r}"
        raise ControllerError(
            f"{scenario.source or 'the scenario'}: [control] controller = {spec!r} would import and run {what}; "
            "a scenario file is data: allow it with --allow-code (allow_code=True in the API)"
        )
    base = scenario.controller_options if spec == scenario.controller else {}
    return load_controller(scenario.resolve_controller(spec), {**base, **dict(options or {})})


class Episode:
    """A run, one control step at a time (see the module docstring).

    ``Episode(scenario, controller, seed, sinks, options)`` builds the run and stops at step 0, after sensing:
    ``obs`` and ``ref`` are what the controller is about to see at step ``k`` of ``n``, ``last_state`` its
    ``state()`` of step ``k - 1`` (None before); ``plant`` and ``controller`` (the :class:`LoadedController`) are
    the run's. ``step(compute)`` runs step ``k`` with ``compute(obs, ref) -> tau`` [N·m] (default the controller's
    own ``compute``; what it raises is a controller fault), integrates, records and stops at the next step; it
    returns False once the run has ended, and ``result`` is then its :class:`RunResult`. ``close()`` ends an
    unfinished run as interrupted.

    Raises :class:`~spacerobot_mj.controllers.ControllerError` (before any step) if the controller cannot be built.
    """

    def __init__(self, scenario: Scenario, controller: Any = None, seed: int | None = None,
                 sinks: Iterable[Sink] = (), options: Mapping[str, Any] | None = None,
                 debug: bool = False, allow_code: bool = False):  # fmt: skip
        from .provenance import provenance

        self._t_wall = time.perf_counter()
        self.debug = debug  # a controller's exception propagates (for a debugger), after the files are closed
        self.traceback: str | None = None
        self.scenario = sc = scenario
        self.controller = loaded = build_controller(sc, controller, options, allow_code)
        self.seed = sc.seed if seed is None else int(seed)
        self.plant = Plant(sc.plant)
        self.belief = self.plant.truth if loaded.needs_truth else sc.belief
        self.n = round(sc.duration_s / sc.control_dt_s) + 1
        self._refs, self._table = _reference(sc, self.plant)
        prov = {**provenance(sc), "controller": loaded.provenance, "seed": self.seed}
        self.info = RunInfo(sc, loaded.name, self.seed, self.belief, self.plant.truth, self.plant.model, prov,
                            self.n)  # fmt: skip
        self.trajectory = Trajectory(self.n, _meta(sc, loaded, self.seed, self.info.provenance))
        self.trajectory.events = self.plant.events  # the same list: a sink's block() sees the events as they happen
        self._rec = Recording(self.plant, self.trajectory, self._table, sc, self.belief)
        self._sinks = list(sinks)
        self._live: list[Any] = [s for s in self._sinks if getattr(s, "live", False)]
        self._started: list[Any] = []  # the sinks whose start() returned: they get the blocks and close()
        self.output_errors: list[OutputError] = []  # sinks that could not write: dropped, the run goes on
        self._suite, self._actuators = _sensing(sc, self.plant, self.seed)
        c = loaded.controller
        self._compute, self._state = c.compute, getattr(c, "state", None)
        self.obs = Observation(t=0.0, q_theta=np.zeros(4), q_theta_dot=np.zeros(4), wrist_force=np.zeros(2))
        self.ref: Reference = self._refs[0]
        self.k: int = 0
        self.last_state: Any = None
        self.result: RunResult | None = None
        self._stage, self._emitted = -1, 0
        self._rows = (self._table.stage.tolist(), self._table.F_yd.tolist(), *self._table.pose_rows())
        self._attempt(self._start)

    # -- the caller's --------------------------------------------------------------------------
    def step(self, compute: Callable[[Observation, Reference], Any] | None = None) -> bool:
        """Run step ``k`` with ``compute`` as the torque law (default the controller's); False once the run has
        ended (then see ``result``)."""
        if self.result is not None:
            raise RuntimeError("Episode.step() after the run ended")
        return self._attempt(self._step, compute or self._compute) and self.result is None

    def close(self) -> None:
        """End an unfinished run (status ``interrupted``; sinks closed); nothing if it has ended."""
        if self.result is None:
            self._end("interrupted", f"interrupted at t = {self.k * self.scenario.control_dt_s:.3f} s")

    # -- the run's -----------------------------------------------------------------------------
    def _attempt(self, fn: Callable[..., None], *args: Any) -> bool:
        """``fn(*args)``; what ends the run early ends it with its status (False), an interrupt after the files
        are closed (:class:`RunInterrupted`), a bug of ours after the files say so."""
        try:
            fn(*args)
            return True
        except (_ControllerFault, ControllerStateError) as exc:
            cause = exc.__cause__ if isinstance(exc.__cause__, Exception) else exc
            self.traceback = "".join(traceback.format_exception(cause))
            self._end("controller_error", str(exc), final=not self.debug)
            if self.debug:
                raise cause from None
        except PhysicsError as exc:
            self._end("force_limit" if isinstance(exc, ForceLimitError) else "diverged", str(exc))
        except (KeyboardInterrupt, SystemExit) as exc:  # SIGTERM as raised by the signal guard
            self.close()
            assert self.result is not None
            raise RunInterrupted(self.result) from exc
        except BaseException as exc:
            self.traceback = "".join(traceback.format_exception(exc))
            self._end("error", f"internal error at step {self.k}: {type(exc).__name__}: {exc}", final=False)
            raise
        return False

    def _start(self) -> None:
        for s in self._sinks:
            try:
                s.start(self.info)
            except (OSError, OutputError) as exc:
                self._drop(s, exc, started=False)
                continue
            self._started.append(s)
        reset = getattr(self.controller.controller, "reset", None)
        if reset is not None:  # what it returns may declare its impedance gains (core/compliance.py)
            self._rec.compliance.declare(_call(reset, "reset", 0, 0.0, self.belief, self.scenario.control_dt_s))
        self._sense(0)

    def _sense(self, k: int) -> None:
        """Step ``k`` up to what the controller sees: its stage, its reference, the sensed state."""
        t = k * self.scenario.control_dt_s
        stage_of, F_yd, X_d, X_d_dot, X_d_ddot = self._rows
        i = stage_of[k]
        if i != self._stage:
            self._stage = _stage_starts(self.plant, self.scenario, i, t)
        ref = self._refs[i]
        ref.X_d, ref.X_d_dot, ref.X_d_ddot, ref.F_yd = X_d[k], X_d_dot[k], X_d_ddot[k], F_yd[k]
        obs = self.plant.observe(self.obs)
        self._rec.snapshot(k)
        if self._suite is not None:  # what the controller gets: delayed, noisy, filtered, quantised
            obs.q_theta, obs.q_theta_dot, obs.wrist_force, obs.wrist_torque = self._suite.sense(
                t, obs.q_theta, obs.q_theta_dot, obs.wrist_force, obs.wrist_torque
            )
            self._rec.record_sensed(k, obs)
        self.k, self.ref = k, ref

    def _step(self, compute: Callable[[Observation, Reference], Any]) -> None:
        k, obs, plant = self.k, self.obs, self.plant
        t = k * self.scenario.control_dt_s
        try:
            tau = compute(obs, self.ref)
        except Exception as exc:
            raise _fault(exc, k, t, "compute") from exc
        try:
            st = self._state() if self._state is not None else None
        except Exception as exc:
            raise _fault(exc, k, t, "state") from exc
        tau = _torque(tau, k, t)
        act = self._actuators
        if act is None:
            plant.actuate(tau)
            tau_applied = tau
        else:  # the actuator model clips to its limits: the plant is told so (saturation watch)
            if not np.isfinite(tau).all():
                raise PhysicsError(f"controller returned non-finite torque at step {k}, t = {t:.3f} s")
            tau_applied = act.apply(tau)
            plant.actuate(tau_applied, limited=act.limit_hit)
        self._rec.record(k, tau, tau_applied, st)
        self.last_state = st
        if k + 1 < self.n:
            plant.step()
            for s in self._live:
                try:
                    s.step(plant, k)
                except (OSError, OutputError) as exc:
                    self._drop(s, exc)
        if (k + 1) % BLOCK_STEPS == 0:
            self._emit()
        if k + 1 == self.n:
            self._end("ok", "")
        else:
            self._sense(k + 1)

    def _emit(self) -> None:
        """The rows derived since the last hand-over, to every sink, as one uncut step."""
        self._rec.flush()
        traj = self.trajectory
        if traj.length > self._emitted and self._started:
            from .interrupts import GUARD  # here: a run without sinks does not load the logging stack

            with GUARD.critical():
                k0, self._emitted = self._emitted, traj.length  # first: a sink that raises is not handed them again
                for s in list(self._started):
                    try:
                        s.block(traj, k0, self._emitted)
                    except (OSError, OutputError) as exc:
                        self._drop(s, exc)

    def _drop(self, sink: Any, exc: BaseException, started: bool = True) -> None:
        """A sink that could not write (an output fault, not the run's): recorded, closed as far as it goes, and
        not fed again; the run goes on."""
        self.output_errors.append(OutputError.of(exc))
        if sink in self._live:
            self._live.remove(sink)
        if started and sink in self._started:
            self._started.remove(sink)
            try:
                sink.close(self.trajectory, "interrupted")
            except (OSError, OutputError):
                pass

    def _end(self, status: str, message: str, final: bool = True) -> None:
        """The last rows to the sinks, the sinks closed, the metrics (``final``: not for a bug of ours, which
        propagates)."""
        from .metrics import compute_metrics

        traj, sc = self.trajectory, self.scenario
        try:
            try:
                if status != "ok":
                    level = "WARNING" if status == "interrupted" else "ERROR"
                    self.plant.event(level, message, self.k * sc.control_dt_s)
            finally:
                self._emit()
        finally:
            started, self._started = self._started, []
            for s in started:
                try:
                    s.close(traj, status)
                except (OSError, OutputError) as exc:
                    self.output_errors.append(OutputError.of(exc))
        if not final:
            return
        traj.meta.update(status=status, message=message, wall_time_s=time.perf_counter() - self._t_wall)
        metrics = compute_metrics(traj, sc)
        traj.meta["wall_time_s"] = metrics["wall_time_s"] = time.perf_counter() - self._t_wall
        self.result = RunResult(sc, self.controller.name, self.seed, traj, metrics, status, message, self.belief,
                                self.plant.truth, self.output_errors, self.traceback)  # fmt: skip


def _sensing(scenario: Scenario, plant: Plant, seed: int):
    """The sensor suite and the actuator model of the scenario (docs/sensing.md); None where they are ideal."""
    from .sensing import ActuatorModel, SensorSuite

    cfg = scenario.sensing
    suite = None if cfg.sensors.ideal else SensorSuite(cfg.sensors, seed, scenario.control_dt_s)
    act = ActuatorModel(cfg.actuators, scenario.control_dt_s, plant.ctrl_lo, plant.ctrl_hi, scenario.source)
    plain = act.ideal and cfg.actuators.torque_limit_nm is None  # the plant's clip to ctrlrange is all there is
    return suite, None if plain else act


def _reference(scenario: Scenario, plant: Plant):
    """Per-stage Reference objects and the whole reference tabulated at the control steps (read-only)."""
    from ..model import plug_pose

    s0 = scenario.stages[0]
    X0 = plug_pose(plant.truth.for_task(s0.holding, s0.tracked), plant.data.qpos[plant.ix.qpos_theta])
    gen = ReferenceGenerator(scenario, X0)
    n = round(scenario.duration_s / scenario.control_dt_s) + 1
    table = gen.table(np.arange(n) * scenario.control_dt_s)
    for a in (table.X_d, table.X_d_dot, table.X_d_ddot):
        a.flags.writeable = False
    return [gen.stage_reference(i) for i in range(len(scenario.stages))], table


def _stage_starts(plant: Plant, scenario: Scenario, i: int, t: float) -> int:
    stage = scenario.stages[i]
    plant.event("INFO", f"stage {i} '{stage.name}' starts", t)
    if stage.grasp and not plant.grasped:
        plant.grasp()
    return i


def _call(fn: Any, what: str, k: int, t: float, *args: Any) -> Any:
    """A controller method, its exceptions turned into a controller fault naming the step."""
    try:
        return fn(*args)
    except Exception as exc:
        raise _fault(exc, k, t, what) from exc


def _fault(exc: Exception, k: int, t: float, what: str) -> _ControllerFault:
    """The controller's exception as a fault whose one line names the raising frame's file and line (the whole
    traceback goes to RunResult.traceback and the run folder's error.txt)."""
    text = " ".join(str(exc).split())
    frames = traceback.extract_tb(exc.__traceback__)
    where = f" ({frames[-1].filename}:{frames[-1].lineno} in {frames[-1].name})" if frames else ""
    return _ControllerFault(
        f"controller {what}() raised {type(exc).__name__}{': ' + text if text else ''}{where} at step {k}, "
        f"t = {t:.3f} s"
    )


def _torque(tau: Any, k: int, t: float) -> np.ndarray:
    """The controller's output as a float array of 4 (else a controller fault)."""
    if type(tau) is np.ndarray and tau.dtype == np.float64 and tau.shape == (4,):
        return tau
    try:
        arr = np.asarray(tau, dtype=float).reshape(-1)
    except Exception:  # noqa: BLE001 - anything that is not 4 numbers (e.g. a tensor that needs grad)
        arr = np.zeros(0)
    if arr.shape != (4,):
        raise _ControllerFault(
            f"controller compute() returned {tau!r:.60} at step {k}, t = {t:.3f} s; expected 4 torques [N·m]"
        )
    return arr


def _meta(scenario: Scenario, loaded: LoadedController, seed: int, prov: dict) -> dict:
    return {
        "scenario": scenario.name,
        "controller": loaded.name,
        "controller_given_truth": loaded.needs_truth,
        "seed": seed,
        "dt_s": scenario.control_dt_s,
        "physics_dt_s": scenario.physics_dt_s,
        "stage_names": [s.name for s in scenario.stages],
        "provenance": prov,
    }
