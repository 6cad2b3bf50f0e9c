"""One run of a spatial scenario: observe -> compute -> actuate -> step -> record, on the spatial plant.

The spatial counterpart of :mod:`spacerobot_mj.core.episode` (``spacerobot-mj run`` dispatches here when the
scenario's ``model`` is ``spatial_robot``): the plant of :mod:`spacerobot_mj.sim.spatial_plant`, a controller of
the protocol of :mod:`spacerobot_mj.controllers.spatial_interface`, the reference lifted from the scenario's
planar rows, and a recording of the ground truth; metrics by :mod:`spacerobot_mj.core.spatial_metrics`. A run ends
``ok``, ``force_limit``, ``diverged`` or ``controller_error`` as a planar one does (docs/metrics.md).

The testbed integrates its own compliant reference X_c (as :mod:`spacerobot_mj.core.compliance` does for the planar
robot): the impedance of Liu & Chen 2023, eq. 6-7 along n with the gains the controller declares, driven by the
sensed wrist force along n and, for the force integral's stuck test, the tracked point's true speed along n. The
spec is judged against it.
"""

from __future__ import annotations

import json
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..controllers.base import IMPEDANCE_MODES, STUCK_FORCE_N, STUCK_SPEED_M_S
from ..controllers.spatial_interface import N_TORQUES, SpatialReference, lift_rows
from ..model.impedance import admittance_step
from .reference import ReferenceGenerator
from .scenario import Scenario

__all__ = ["SpatialEpisode", "SpatialRunResult", "planar_pose", "run_spatial", "save_spatial"]

_GAIN_KEYS = ("M_Bt", "B_Bt", "K_Bt", "force_integral", "integral_leak")


@dataclass
class SpatialRunResult:
    """A finished spatial run: ``arrays`` (the recorded channels, one row per control step), ``metrics`` (the
    metrics.json dictionary), ``events``."""

    scenario: Scenario
    controller: str
    seed: int
    arrays: dict[str, np.ndarray]
    metrics: dict
    status: str
    message: str
    events: list = field(default_factory=list)
    traceback: str | None = None
    provenance: dict = field(default_factory=dict)


def planar_pose(R0: np.ndarray, p: np.ndarray, R: np.ndarray) -> np.ndarray:
    """The planar row [theta0, x, y, theta_t] of a spatial pose in the arm's plane (the inverse of
    :func:`~spacerobot_mj.controllers.spatial_interface.lift_rows`): clockwise angles about z."""
    th0 = -float(np.arctan2(R0[1, 0], R0[0, 0]))
    tht = float(np.arctan2(R[0, 1], R[1, 1]))  # the tracked frame's +y is (sin theta_t, cos theta_t, 0)
    return np.array([th0, p[0], p[1], tht])


class _Compliance:
    """The testbed's X_c along n (module docstring): the declared gains, the state restarted where the mode
    changes."""

    def __init__(self, declared: Any):
        self.gains = None
        if isinstance(declared, dict) and all(k in declared for k in _GAIN_KEYS[:3]):
            self.gains = [float(declared.get(k, 0.0)) for k in _GAIN_KEYS]
        self.x, self.mode = np.zeros(4), 0

    def step(self, dt: float, mode: int, F_yd: float, F_sensed: float, speed: float, state: Any) -> np.ndarray:
        if isinstance(state, dict) and all(k in state for k in _GAIN_KEYS[:3]):
            self.gains = [float(state.get(k, 0.0)) for k in _GAIN_KEYS]
        if mode != self.mode:
            self.x[:], self.mode = 0.0, mode
        if mode == 0 or self.gains is None:
            return np.zeros(3)
        e_F = F_yd - (F_sensed if mode == 2 else 0.0)
        stuck = abs(F_sensed) > STUCK_FORCE_N and abs(speed) < STUCK_SPEED_M_S
        M, B, K, k_i, leak = self.gains
        admittance_step(self.x, dt, M, B, K, k_i, leak, e_F, stuck)
        return self.x[:3].copy()


class SpatialEpisode:
    """A spatial run, one control step at a time (the planar :class:`~spacerobot_mj.core.episode.Episode`'s shape).

    ``SpatialEpisode(scenario, controller, seed, options)`` builds the run and stops at step 0, sensed: ``obs`` and
    ``ref`` are what the controller is about to see at step ``k`` of ``n``. ``step(compute)`` runs step ``k`` with
    ``compute(obs, ref) -> 9 torques`` (default the controller's), integrates, records and senses the next step;
    False once the run has ended (``result`` is then its :class:`SpatialRunResult`).
    """

    def __init__(self, scenario: Scenario, controller: Any = None, seed: int | None = None,
                 options: dict | None = None) -> None:  # fmt: skip
        from ..controllers.spatial_loading import load_spatial_controller
        from ..sim.spatial_plant import SpatialPlant
        from ..sim.spatial_recorder import SpatialRecorder

        self._t_wall = time.perf_counter()
        self.scenario = sc = scenario
        spec = controller if controller is not None else sc.controller
        base = sc.controller_options if spec == sc.controller else {}
        self.controller = loaded = load_spatial_controller(spec, {**base, **dict(options or {})})
        self._ctrl = ctrl = loaded.controller
        self.seed = sc.seed if seed is None else int(seed)
        self.plant = plant = SpatialPlant(sc)
        self.dt, self.n = sc.control_dt_s, round(sc.duration_s / sc.control_dt_s) + 1
        gen = ReferenceGenerator(sc, planar_pose(*plant.truth_pose(sc.stages[0].tracked)))
        self._table = table = gen.table(np.arange(self.n) * self.dt)
        self._lifted = lift_rows(table.X_d, table.X_d_dot, table.X_d_ddot)
        self._axes = np.array([[s.axis[1], s.axis[2], 0.0] for s in sc.stages])
        self._modes = [IMPEDANCE_MODES.index(s.impedance) for s in sc.stages]
        self._rec = SpatialRecorder(self.n, plant)
        self._tip = np.array([s.tracked == "plug_tip" for s in sc.stages])
        declared = ctrl.reset(sc.spatial_belief, self.dt) if callable(getattr(ctrl, "reset", None)) else None
        self._comp = _Compliance(declared)
        self._state_fn = getattr(ctrl, "state", None)
        self.result: SpatialRunResult | None = None
        self._stage = -1
        self.ref = SpatialReference()
        self.k = 0
        self.s = np.zeros(3)  # the testbed's admittance [s, s_dot, s_ddot] of the last step
        self._sense(0)

    def _sense(self, k: int) -> None:
        sc, plant = self.scenario, self.plant
        i = int(self._table.stage[k])
        st = sc.stages[i]
        if i != self._stage:
            self._stage = i
            plant.event("INFO", f"stage {i} '{st.name}' starts", k * self.dt)
            if st.grasp and not plant.grasped:
                plant.grasp()
            self.ref = SpatialReference(axis=self._axes[i], impedance=st.impedance, holding=st.holding,
                                        tracked=st.tracked, stage_index=i, stage=st.name)  # fmt: skip
        ref = self.ref
        for key, rows in self._lifted.items():
            setattr(ref, key, rows[k])
        ref.F_yd, ref.X_d = float(self._table.F_yd[k]), self._table.X_d[k]
        self.obs = plant.observe()
        self.k = k

    def step(self, compute: Any = None) -> bool:
        """Run step ``k`` (module docstring); False once the run has ended."""
        from ..sim.plant import ForceLimitError, PhysicsError

        if self.result is not None:
            raise RuntimeError("SpatialEpisode.step() after the run ended")
        k, obs, ref, plant = self.k, self.obs, self.ref, self.plant
        try:
            tau_cmd = np.asarray((compute or self._ctrl.compute)(obs, ref), dtype=float).reshape(-1)
            if tau_cmd.shape != (N_TORQUES,):
                raise ValueError(f"returned {tau_cmd.size} values; expected {N_TORQUES} torques [N·m]")
            state = self._state_fn() if callable(self._state_fn) else None
        except Exception as exc:  # noqa: BLE001 - any fault of the controller ends the run as its fault
            tb = "".join(traceback.format_exception(exc))
            self._end(k, "controller_error", f"controller raised {type(exc).__name__}: {exc} at step {k}", tb)
            return False
        try:
            tau = plant.actuate(tau_cmd)
            st = self.scenario.stages[ref.stage_index]
            n = self._axes[ref.stage_index]
            F, speed = self._rec.compliance_inputs(obs.wrist_force, st.tracked, n)
            self.s = self._comp.step(self.dt, self._modes[ref.stage_index], ref.F_yd, F, speed, state)
            self._rec.record(k, tau_cmd, tau, float(self.s[0]), state)
            if k + 1 == self.n:
                self._end(k + 1, "ok", "")
                return False
            plant.step()
        except PhysicsError as exc:
            self._end(k, "force_limit" if isinstance(exc, ForceLimitError) else "diverged", str(exc))
            return False
        self._sense(k + 1)
        return True

    def _end(self, rows: int, status: str, message: str, tb: str | None = None) -> None:
        from .provenance import provenance
        from .spatial_metrics import compute_spatial_metrics

        sc, plant = self.scenario, self.plant
        if status != "ok":
            plant.event("ERROR", message, self.k * self.dt)
        arrays = self._rec.arrays(rows, self._table, self._lifted, self._axes, self._tip)
        prov = {**provenance(sc), "controller": self.controller.provenance, "seed": self.seed}
        meta = {"scenario": sc.name, "model": sc.model, "controller": self.controller.name, "seed": self.seed,
                "status": status, "message": message, "dt_s": self.dt, "physics_dt_s": sc.physics_dt_s,
                "stage_names": [s.name for s in sc.stages], "provenance": prov}  # fmt: skip
        metrics = compute_spatial_metrics(arrays, sc, plant.events, meta)
        metrics["wall_time_s"] = time.perf_counter() - self._t_wall
        self.result = SpatialRunResult(sc, self.controller.name, self.seed, arrays, metrics, status, message,
                                       list(plant.events), tb, prov)  # fmt: skip


def run_spatial(scenario: Scenario, controller: Any = None, seed: int | None = None,
                options: dict | None = None) -> SpatialRunResult:  # fmt: skip
    """Run a spatial scenario with ``controller`` (a name, ``file.py:Name``, an object; default the scenario's)."""
    ep = SpatialEpisode(scenario, controller, seed, options)
    while ep.step():
        pass
    assert ep.result is not None
    return ep.result


def save_spatial(result: SpatialRunResult, out: Path, mcap: bool = False, video: bool = False,
                 camera: str = "tracking", plots: bool = False) -> list[Path]:  # fmt: skip
    """metrics.json, scenario.toml and trajectory.npz of a spatial run into ``out`` (each written whole); with
    ``mcap`` run.mcap (``/tf`` and ``/scene`` in 3-D, ``/log``: :mod:`spacerobot_mj.output.spatial_mcap`), with
    ``video`` video.mp4 (the MJCF camera ``camera`` replayed from the recorded qpos:
    :func:`~spacerobot_mj.output.video.render_qpos`), with ``plots`` plots/ (:mod:`spacerobot_mj.output.spatial_plots`).
    The sinks are fed by the recorded rows after the run: data flows one way."""
    from ..core.tomlw import dumps
    from ..output.files import write_atomic, write_json_atomic
    from .scenario import apply_overrides

    out = Path(out)
    sc = result.scenario
    write_json_atomic(out / "metrics.json", result.metrics)
    raw = apply_overrides(sc.raw, {"seed": result.seed})
    raw["control"] = {**raw.get("control", {}), "controller": result.controller}
    head = f"# The scenario as this run ran it ({sc.source or 'built in code'}), with its controller and seed.\n"
    write_atomic(out / "scenario.toml", lambda p: p.write_text(head + dumps(raw), encoding="utf-8"))
    meta = {"schema_version": 1, "meta": {k: result.metrics[k] for k in ("scenario", "controller", "seed", "status",
            "message")}, "events": result.events, "provenance": result.provenance}  # fmt: skip

    def npz(p: Path) -> None:
        with open(p, "wb") as f:
            np.savez(f, __meta__=np.array(json.dumps(meta, default=str)), **result.arrays)  # type: ignore[arg-type]

    write_atomic(out / "trajectory.npz", npz)
    if result.traceback:
        write_atomic(out / "error.txt", lambda p: p.write_text(result.traceback or "", encoding="utf-8"))
    files = [out / "metrics.json", out / "scenario.toml", out / "trajectory.npz"]
    if mcap:
        from ..output.spatial_mcap import write_spatial_mcap

        files.append(write_spatial_mcap(result, out / "run.mcap"))
    if video:
        from ..output.video import render_qpos

        A = result.arrays
        write_atomic(out / "video.mp4", lambda p: render_qpos(sc, A["qpos"], A["t"], p, camera=camera))
        files.append(out / "video.mp4")
    if plots:
        from ..output.spatial_plots import plot_spatial_run

        files += plot_spatial_run(result.arrays, out / "plots", sc, result.status)
    return files
