"""The one module where a study calls the run API (spacerobot_mj.run, the run directory, the controller loader).

Everything a worker executes is here and importable by name (``spacerobot_mj.study.task``), so it runs on
a remote cluster whose workers have the package installed. A task gets small inputs only: the scenario
text, its dispersed overrides, a controller name (passed through as a string) and the run's seed; the
plant is built on the worker. The scenario's own ``seed`` is not used: the run's seed is passed as the run
seed (it drives the sensor noise).
"""

from __future__ import annotations

import functools
import math
import os
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from ..core.tomlw import dumps
from .keys import split_overrides, with_vectors
from .table import env_columns, flatten_metrics

__all__ = ["run_scenario", "run_one", "rerun_to_dir", "warm_up", "worker_name"]

#: statuses of a row; "interrupted" rows are never stored (the run did not finish; --resume reruns it)
STATUS_INVALID = "invalid"  # the dispersed parameters give an invalid scenario (e.g. a normal's tail)
STATUS_ERROR = "error"  # the run raised
STATUS_INTERRUPTED = "interrupted"


@functools.lru_cache(maxsize=8)
def _raw(scenario_text: str) -> dict:
    return tomllib.loads(scenario_text)


def scenario_text_with(scenario_text: str, overrides: dict) -> str:
    """The scenario file of one run: the study's scenario with the run's dispersed scenario keys written in (a
    vector one of them indexes with the loader's value first); controller options are not scenario keys."""
    from ..core.scenario import apply_overrides

    keys, _ = split_overrides(overrides)
    if not keys:
        return scenario_text
    return dumps(apply_overrides(with_vectors(_raw(scenario_text), keys), keys))


def run_scenario(scenario_text: str, src: str, overrides: dict):
    """The run's Scenario, parsed from :func:`scenario_text_with` (the same text a rerun writes to disk)."""
    from ..core.scenario import parse_scenario

    return parse_scenario(tomllib.loads(scenario_text_with(scenario_text, overrides)), src)


def worker_name() -> str:
    """The Dask worker's address, or ``local`` outside a worker; with the process id."""
    try:
        from distributed import get_worker

        name = str(get_worker().address)
    except (ImportError, ValueError):
        name = "local"
    return f"{name} pid {os.getpid()}"


def _trajectory_summary(result) -> dict:
    """A compact summary of the recorded trajectory (what a row keeps instead of the MCAP)."""
    T = result.trajectory
    n = T.length
    out: dict = {"trajectory.steps": n, "trajectory.t_end_s": float(T["t"][-1]) if n else None}
    X = T["X"][-1] if n else np.full(4, np.nan)
    for j, name in enumerate(("theta0_rad", "x_m", "y_m", "theta_t_rad")):
        out[f"trajectory.final_X.{name}"] = float(X[j]) if n and math.isfinite(X[j]) else None
    v = T["plug_speed"]
    out["trajectory.max_abs_plug_speed_m_s"] = float(np.nanmax(np.abs(v))) if n and np.isfinite(v).any() else None
    return out


def _spatial_summary(result) -> dict:
    """:func:`_trajectory_summary` of a spatial run: the tracked point's final position from O1 (carrier frame)."""
    A = result.arrays
    n = len(A["t"])
    out: dict = {"trajectory.steps": n, "trajectory.t_end_s": float(A["t"][-1]) if n else None}
    for j, name in enumerate(("x_m", "y_m", "z_m")):
        out[f"trajectory.final_p.{name}"] = float(A["p"][-1, j]) if n else None
    out["trajectory.max_abs_plug_speed_m_s"] = float(np.abs(A["plug_speed"]).max()) if n else None
    return out


def _run(scenario, controller: str, seed: int, options: dict | None = None) -> tuple[Any, dict]:
    """A run of either robot with the controller's ``options`` (None: its defaults): (result, its trajectory
    summary)."""
    if scenario.spatial:
        from ..core.spatial_run import run_spatial

        spatial = run_spatial(scenario, controller, seed, options)
        return spatial, _spatial_summary(spatial)
    from ..core.loop import run

    result = run(scenario, controller, seed, options=options)
    return result, _trajectory_summary(result)


def run_one(scenario_text: str, src: str, overrides: dict, controller: str, seed: int) -> dict:
    """Run one study run; returns its row without the study's bookkeeping columns (run_id, sample, ...).
    ``overrides``: the dispersed scenario keys and ``controller.<option>`` values (the controller's options).

    Never raises for a run that fails: an invalid parameter set, a divergence or an exception is a row with
    its ``status`` and ``message``.
    """

    t0 = time.perf_counter()
    row: dict = {"status": "ok", "message": "", "success": False}
    try:
        scenario = run_scenario(scenario_text, src, overrides)
    except ValueError as exc:  # a ScenarioError, or no vector for an indexed key
        row.update(status=STATUS_INVALID, message=str(exc))
    else:
        try:
            result, summary = _run(scenario, controller, seed, split_overrides(overrides)[1] or None)
            metrics = result.metrics
            row.update(status=result.status, message=result.message, success=bool(metrics["success"]))
            row.update(flatten_metrics(metrics))
            row["criteria_failed"] = ", ".join(metrics["criteria_failed"])  # which verdicts were missed, as text
            row.update(summary)
            row.update(env_columns(metrics))
        except Exception as exc:  # noqa: BLE001 - a run that raises is a row, the study goes on
            msg = " ".join(f"{type(exc).__name__}: {exc}".split())
            row.update(status=STATUS_ERROR, message=msg)
    row["wall_time_s"] = time.perf_counter() - t0
    row["worker"] = worker_name()
    return row


def rerun_to_dir(
    scenario_text: str, src: str, overrides: dict, controller: str, seed: int, out: Path, mcap: bool, video: bool
) -> dict:
    """Run one study run again with full artifacts (metrics.json, run.mcap, plots, video if asked) in ``out``;
    returns the row's columns (flattened metrics, trajectory summary). The run's scenario (dispersed values written in)
    is saved as ``out/scenario.toml`` first and loaded from there."""
    from ..core.scenario import load_scenario
    from ..output.run_to_dir import run_to_dir

    out.mkdir(parents=True, exist_ok=True)
    path = out / "scenario.toml"
    path.write_text(scenario_text_with(scenario_text, overrides), encoding="utf-8")
    scenario = load_scenario(path)
    options = split_overrides(overrides)[1] or None
    if scenario.spatial:  # the same files as `run` on a spatial scenario (written after the run from its rows)
        from ..core.spatial_run import save_spatial

        result, summary = _run(scenario, controller, seed, options)
        save_spatial(result, out, mcap=mcap, video=video, plots=True)
    else:
        result = run_to_dir(scenario, controller, seed, out, mcap=mcap, video=video, progress=False, options=options)
        summary = _trajectory_summary(result)
    metrics = result.metrics
    return {"status": result.status, "message": result.message, "success": bool(metrics["success"]),
            **flatten_metrics(metrics), "criteria_failed": ", ".join(metrics["criteria_failed"]),
            **summary, **env_columns(metrics)}  # fmt: skip


def warm_up(scenario_text: str, src: str, controllers: tuple[str, ...]) -> str:
    """Load (or compile, once) every kernel a run of these controllers uses, in this process: a few steps of
    each (the scenario cut to its first 10 ms). Called on every worker before the first task (``Client.run`` / a
    worker plugin)."""
    from dataclasses import replace

    sc = run_scenario(scenario_text, src, {})
    first = replace(sc.stages[0], t_end=min(sc.stages[0].t_end, 0.01))
    short = replace(sc, duration_s=first.t_end, stages=(first,))
    for c in controllers:
        _run(short, c, 0)
    return worker_name()
