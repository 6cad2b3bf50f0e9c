"""The run loop: observe -> compute -> actuate -> step -> record, once per control step, and nothing else.

``run(scenario, controller)`` builds the plant (:mod:`spacerobot_mj.sim.plant`), the controller (any object
with ``compute(obs, ref)``, or a name, ``file.py:Name``, ``package.module:Name``), the reference and the
recorder, then steps. A run always ends with a status: ``ok``; ``jammed`` (the contact force above the
scenario's force limit for 50 ms); ``diverged`` (MuJoCo's warnings, persistent saturation, a non-finite torque);
``controller_error`` (the controller raised or
returned something that is not 4 torques); ``interrupted`` (Ctrl-C, SIGTERM). Its :class:`RunResult` carries
the :class:`~spacerobot_mj.core.trajectory.Trajectory` and the metrics.json dictionary.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers.interface import Observation, Reference
from ..controllers.loading import ControllerError, LoadedController, check_instance, load_controller
from ..model.params import RobotParams
from ..sim.plant import JamError, PhysicsError, Plant, believed_params
from ..sim.recorder import BLOCK_STEPS, ControllerStateError, Recorder
from .reference import ReferenceGenerator
from .scenario import Scenario
from .sinks import RunInfo, Sink
from .trajectory import Trajectory

__all__ = ["Episode", "RunResult", "run", "build_controller"]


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

    @property
    def events(self) -> list[tuple[float, str, str]]:
        return self.trajectory.events

    @property
    def wall_time_s(self) -> float:
        return float(self.trajectory.meta.get("wall_time_s", 0.0))

    def save(self, out: Path, mcap: bool = True, video: bool = False, plots: bool = True,
             camera: str = "tracking") -> Path:  # fmt: skip
        """Write the artifacts the CLI writes into ``out`` (created): metrics.json, scenario.toml, trajectory.npz,
        plots/ and (``mcap``) run.mcap replayed from the trajectory, (``video``) video.mp4 rendered from it."""
        from ..output.rundir import save_result

        return save_result(self, Path(out), mcap=mcap, video=video, plots=plots, camera=camera)


def build_controller(scenario: Scenario, controller: Any = None, options: Mapping[str, Any] | None = None
                     ) -> LoadedController:  # fmt: skip
    """The run's controller: ``controller`` (an object, or a name/spec; default the scenario's), built with the
    scenario's ``[control] options`` when it is the scenario's controller, then ``options`` over them."""
    if isinstance(controller, LoadedController):
        return controller
    if controller is not None and not isinstance(controller, str):
        if options:
            raise ControllerError("options apply to a controller given by name, not to a controller object")
        label = getattr(controller, "name", None) or type(controller).__name__
        check_instance(controller, label)
        return LoadedController(controller, str(label), bool(getattr(controller, "needs_truth", False)))
    spec = controller or scenario.controller
    base = scenario.controller_options if spec == scenario.controller else {}
    return load_controller(scenario.resolve_controller(spec), {**base, **dict(options or {})})


def run(scenario: Scenario, controller: Any = None, seed: int | None = None, sinks: Iterable[Sink] = (),
        options: Mapping[str, Any] | None = None) -> RunResult:  # fmt: skip
    """Run ``scenario`` with ``controller`` to the end (or to a failure); see the module docstring.

    Raises :class:`~spacerobot_mj.controllers.ControllerError` (before any step) if the controller cannot be built.
    """
    try:
        next(_loop(scenario, controller, seed, sinks, options, None))  # without an Episode it never pauses
    except StopIteration as done:
        return done.value
    raise AssertionError("the run loop paused without an Episode")


class Episode:
    """:func:`run` one control step at a time, each step's torque law given by the caller (``spacerobot_mj.gym``).

    ``Episode(scenario, controller, seed, sinks, options)`` builds the run as :func:`run` does and stops at step 0,
    after sensing: ``obs`` and ``ref`` are what the controller is about to see at step ``k`` of ``n``,
    ``last_state`` its ``state()`` of step ``k - 1`` (None before); ``plant`` and ``controller`` (the
    :class:`LoadedController`) are the run's. ``step(compute)`` runs step ``k`` with
    ``compute(obs, ref) -> tau`` [N·m] in place of the controller's own ``compute`` (what it raises is a controller
    fault, as in :func:`run`), integrates, records and stops at the next step; it returns False once the run has
    ended, and ``result`` is then its :class:`RunResult`. With ``controller.controller.compute`` at every step the
    result is :func:`run`'s, bit for bit: it is the same loop. ``close()`` ends an unfinished run as interrupted.
    """

    def __init__(self, scenario: Scenario, controller: Any = None, seed: int | None = None,
                 sinks: Iterable[Sink] = (), options: Mapping[str, Any] | None = None):  # fmt: skip
        self.k, self.n = 0, 0
        self.obs: Observation | None = None
        self.ref: Reference | None = None
        self.last_state: Any = None
        self.plant: Plant | None = None
        self.controller: LoadedController | None = None
        self.result: RunResult | None = None
        self._steps = _loop(scenario, controller, seed, sinks, options, self)
        self._advance(None)

    def step(self, compute: Callable[[Observation, Reference], Any]) -> bool:
        """Run step ``k`` with ``compute`` as the torque law; False once the run has ended (then see ``result``)."""
        if self.result is not None:
            raise RuntimeError("Episode.step() after the run ended")
        return self._advance(compute)

    def close(self) -> None:
        """End an unfinished run (status ``interrupted``; sinks closed); nothing if it has ended."""
        self._steps.close()

    def _advance(self, compute: Any) -> bool:
        try:
            self._steps.send(compute)
        except StopIteration as done:
            self.result = done.value
            return False
        return True


def _loop(scenario: Scenario, controller: Any, seed: int | None, sinks: Iterable[Sink],
          options: Mapping[str, Any] | None, episode: Episode | None):  # fmt: skip
    """The run loop of :func:`run` (``episode`` None: it never pauses) and :class:`Episode` (it pauses after each
    step's sensing and takes that step's torque law); returns the :class:`RunResult`."""
    from .metrics import compute_metrics
    from .provenance import provenance

    t_wall = time.perf_counter()
    loaded = build_controller(scenario, controller, options)
    ctrl = loaded.controller
    seed = scenario.seed if seed is None else int(seed)
    plant = Plant(scenario)
    belief = plant.truth if loaded.needs_truth else believed_params(scenario)
    n = round(scenario.duration_s / scenario.control_dt_s) + 1
    refs, table = _reference(scenario, plant)
    info = RunInfo(scenario, loaded.name, seed, belief, plant.truth, plant.model, provenance(scenario), n)
    traj = Trajectory(n, _meta(scenario, loaded, seed, info.provenance))
    traj.events = plant.events  # the same list: a sink's block() sees the events as they happen
    rec = Recorder(plant, traj, table, scenario)
    sinks = list(sinks)
    live: list[Any] = [s for s in sinks if getattr(s, "live", False)]
    suite, actuators = _sensing(scenario, plant, seed)
    reset, state = getattr(ctrl, "reset", None), getattr(ctrl, "state", None)
    status, message, emitted = "ok", "", 0
    obs = Observation(t=0.0, q_theta=np.zeros(4), q_theta_dot=np.zeros(4), wrist_force=np.zeros(2))
    k, st = 0, None
    if episode is not None:
        episode.plant, episode.controller, episode.n, episode.obs = plant, loaded, n, obs

    def emit() -> None:  # the rows derived since the last hand-over, to every sink, as one uncut step
        nonlocal emitted
        rec.flush()
        if traj.length > emitted and started:
            from .interrupts import GUARD  # here: a run without sinks does not load the logging stack

            with GUARD.critical():
                k0, emitted = emitted, traj.length  # first: a sink that raises is not handed these rows again
                for s in started:
                    s.block(traj, k0, emitted)

    started: list[Any] = []  # the sinks whose start() returned: they get the blocks and close()
    try:
        try:
            for s in sinks:
                s.start(info)
                started.append(s)
            if reset is not None:
                _call(reset, "reset", 0, 0.0, belief, scenario.control_dt_s)
            stage, dt, compute = -1, scenario.control_dt_s, ctrl.compute
            stage_of: list[int] = table.stage.tolist()
            F_yd: list[float] = table.F_yd.tolist()
            X_d, X_d_dot, X_d_ddot = table.pose_rows()
            for k in range(n):
                t = k * dt
                i = stage_of[k]
                if i != stage:
                    stage = _stage_starts(plant, scenario, i, t)
                ref = refs[i]
                ref.X_d, ref.X_d_dot, ref.X_d_ddot, ref.F_yd = X_d[k], X_d_dot[k], X_d_ddot[k], F_yd[k]
                plant.observe(obs, t)
                rec.snapshot(k)
                if suite is not None:  # what the controller gets: delayed, noisy, filtered, quantised
                    obs.q_theta, obs.q_theta_dot, obs.wrist_force, obs.wrist_torque = suite.sense(
                        t, obs.q_theta, obs.q_theta_dot, obs.wrist_force, obs.wrist_torque
                    )
                    rec.record_sensed(k, obs)
                if episode is not None:
                    episode.k, episode.ref, episode.last_state = k, ref, st
                    compute = yield  # this step's torque law, from Episode.step
                try:
                    tau = compute(obs, ref)
                except Exception as exc:
                    raise _fault(exc, k, t, "compute") from exc
                try:
                    st = state() if state is not None else None
                except Exception as exc:
                    raise _fault(exc, k, t, "state") from exc
                tau = _torque(tau, k, t)
                if actuators is None:
                    plant.actuate(tau, k, t)
                    tau_applied = tau
                else:  # the actuator model clips to its limits: the plant is told so (saturation watch)
                    if not np.isfinite(tau).all():
                        raise PhysicsError(f"controller returned non-finite torque at step {k}, t = {t:.3f} s")
                    tau_applied = actuators.apply(tau)
                    plant.actuate(tau_applied, k, t, limited=actuators.limit_hit)
                rec.record(k, tau, tau_applied, st)
                if k + 1 < n:
                    plant.step(k, t)
                    for s in live:
                        s.step(plant, k)
                if (k + 1) % BLOCK_STEPS == 0:
                    emit()
        except JamError as exc:
            status, message = "jammed", str(exc)
        except PhysicsError as exc:
            status, message = "diverged", str(exc)
        except (_ControllerFault, ControllerStateError) as exc:
            status, message = "controller_error", str(exc)
        except (KeyboardInterrupt, SystemExit, GeneratorExit):  # SIGTERM as raised by the signal guard; Episode.close
            status, message = "interrupted", f"interrupted at t = {k * scenario.control_dt_s:.3f} s"
        except BaseException as exc:  # a bug of ours: the files say so, then it propagates
            status, message = "error", f"internal error at step {k}: {type(exc).__name__}: {exc}"
            raise
        finally:
            if status != "ok":
                plant.event(k * scenario.control_dt_s, "WARNING" if status == "interrupted" else "ERROR", message)
            emit()
    finally:
        for s in started:
            s.close(traj, status)
    traj.meta.update(status=status, message=message, wall_time_s=time.perf_counter() - t_wall)
    metrics = compute_metrics(traj, scenario)
    traj.meta["wall_time_s"] = metrics["wall_time_s"] = time.perf_counter() - t_wall
    return RunResult(scenario, loaded.name, seed, traj, metrics, status, message, belief, plant.truth)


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
    plant.event(t, "INFO", f"stage {i} '{stage.name}' starts")
    if stage.grasp and not plant.grasped:
        plant.grasp(t)
    return i


def _call(fn: Any, what: str, k: int, t: float, *args: Any) -> Any:
    """A controller method, its exceptions turned into a controller fault naming the step."""
    try:
        return fn(*args)
    except Exception as exc:
        raise _fault(exc, k, t, what) from exc


def _fault(exc: Exception, k: int, t: float, what: str) -> _ControllerFault:
    text = " ".join(str(exc).split())
    return _ControllerFault(
        f"controller {what}() raised {type(exc).__name__}{': ' + text if text else ''} at step {k}, t = {t:.3f} s"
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
