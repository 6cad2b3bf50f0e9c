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

__all__ = ["SpatialRunResult", "planar_pose", "run_spatial", "save_spatial"]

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


def run_spatial(scenario: Scenario, controller: Any = None, seed: int | None = None,
                options: dict | None = None) -> SpatialRunResult:  # fmt: skip
    """Run a spatial scenario with ``controller`` (a name, ``file.py:Name``, an object; default the scenario's)."""
    from ..controllers.spatial_loading import load_spatial_controller
    from ..sim.plant import PhysicsError
    from ..sim.spatial_plant import SpatialPlant
    from ..sim.spatial_recorder import SpatialRecorder
    from .provenance import provenance
    from .spatial_metrics import compute_spatial_metrics

    t_wall = time.perf_counter()
    sc = scenario
    spec = controller if controller is not None else sc.controller
    base = sc.controller_options if spec == sc.controller else {}
    loaded = load_spatial_controller(spec, {**base, **dict(options or {})})
    ctrl = loaded.controller
    seed = sc.seed if seed is None else int(seed)
    plant = SpatialPlant(sc)
    dt, n = sc.control_dt_s, round(sc.duration_s / sc.control_dt_s) + 1
    s0 = sc.stages[0]
    gen = ReferenceGenerator(sc, planar_pose(*plant.truth_pose(s0.tracked)))
    table = gen.table(np.arange(n) * dt)
    lifted = lift_rows(table.X_d, table.X_d_dot, table.X_d_ddot)
    axes = np.array([[s.axis[1], s.axis[2], 0.0] for s in sc.stages])
    modes = [IMPEDANCE_MODES.index(s.impedance) for s in sc.stages]
    rec = SpatialRecorder(n, plant)
    tip = np.array([s.tracked == "plug_tip" for s in sc.stages])
    declared = ctrl.reset(sc.spatial_belief, dt) if callable(getattr(ctrl, "reset", None)) else None
    comp = _Compliance(declared)
    status, message, tb = "ok", "", None
    stage_i = -1
    ref = SpatialReference()
    k = 0
    try:
        for k in range(n):
            t = k * dt
            i = int(table.stage[k])
            st = sc.stages[i]
            if i != stage_i:
                stage_i = i
                plant.event("INFO", f"stage {i} '{st.name}' starts", t)
                if st.grasp and not plant.grasped:
                    plant.grasp()
                ref = SpatialReference(axis=axes[i], impedance=st.impedance, holding=st.holding, tracked=st.tracked,
                                       stage_index=i, stage=st.name)  # fmt: skip
            for key, rows in lifted.items():
                setattr(ref, key, rows[k])
            ref.F_yd, ref.X_d = float(table.F_yd[k]), table.X_d[k]
            obs = plant.observe()
            try:
                tau_cmd = np.asarray(ctrl.compute(obs, ref), dtype=float).reshape(-1)
                if tau_cmd.shape != (N_TORQUES,):
                    raise ValueError(f"returned {tau_cmd.size} values; expected {N_TORQUES} torques [N·m]")
                state = ctrl.state() if callable(getattr(ctrl, "state", None)) else None
            except Exception as exc:  # noqa: BLE001 - any fault of the controller ends the run as its fault
                tb = "".join(traceback.format_exception(exc))
                status, message = "controller_error", f"controller raised {type(exc).__name__}: {exc} at step {k}"
                break
            tau = plant.actuate(tau_cmd)
            s = comp.step(dt, modes[i], ref.F_yd, *rec.compliance_inputs(obs.wrist_force, st.tracked, axes[i]), state)
            rec.record(k, tau_cmd, tau, float(s[0]), state)
            if k + 1 < n:
                plant.step()
    except PhysicsError as exc:
        from ..sim.plant import ForceLimitError

        status = "force_limit" if isinstance(exc, ForceLimitError) else "diverged"
        message = str(exc)
    if status != "ok":
        plant.event("ERROR", message, k * dt)
    arrays = rec.arrays(k + 1 if status == "ok" else k, table, lifted, axes, tip)
    prov = {**provenance(sc), "controller": loaded.provenance, "seed": seed}
    meta = {"scenario": sc.name, "model": sc.model, "controller": loaded.name, "seed": seed, "status": status,
            "message": message, "dt_s": dt, "physics_dt_s": sc.physics_dt_s,
            "stage_names": [s.name for s in sc.stages], "provenance": prov}  # fmt: skip
    metrics = compute_spatial_metrics(arrays, sc, plant.events, meta)
    metrics["wall_time_s"] = time.perf_counter() - t_wall
    return SpatialRunResult(sc, loaded.name, seed, arrays, metrics, status, message, list(plant.events), tb, prov)


def save_spatial(result: SpatialRunResult, out: Path) -> list[Path]:
    """metrics.json, scenario.toml and trajectory.npz of a spatial run into ``out`` (each written whole)."""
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
    return [out / "metrics.json", out / "scenario.toml", out / "trajectory.npz"]
