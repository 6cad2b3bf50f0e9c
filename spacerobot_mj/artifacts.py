"""Run directories and their files: running a scenario into one (`run_to_dir`), atomic JSON,
the resolved scenario, provenance."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "OutputExistsError",
    "prepare_run_dir",
    "write_json_atomic",
    "provenance",
    "to_jsonable",
    "run_to_dir",
]


class OutputExistsError(FileExistsError):
    """The run directory already holds a run; pass --force to overwrite."""


#: What a run writes into its directory; ``--force`` removes these first, so that no artifact of an
#: earlier run (a video, an MCAP the new run does not write) is left beside the new one.
RUN_ARTIFACTS = ("metrics.json", "run.mcap", "run.mcap.part", "video.mp4", "scenario.toml", "trajectory.npz", "plots")


def prepare_run_dir(path: Path, force: bool) -> Path:
    """Create the run directory; refuse to overwrite an existing run unless ``force``, which removes the earlier
    run's artifacts (:data:`RUN_ARTIFACTS`) if the directory holds a run (its ``metrics.json``); other files
    are left alone."""
    path = Path(path)
    if path.exists() and any(path.iterdir()) and not force:
        raise OutputExistsError(f"{path}: output directory is not empty; use --force to overwrite it")
    path.mkdir(parents=True, exist_ok=True)
    earlier_run = (path / "metrics.json").exists()
    for name in RUN_ARTIFACTS if earlier_run else ():
        p = path / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()
    return path


def to_jsonable(x):
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, np.floating | float):
        v = float(x)
        return v if np.isfinite(v) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def write_json_atomic(path: Path, data: dict) -> None:
    """Write JSON to a temporary file in the same folder, then rename it into place."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            json.dump(to_jsonable(data), f, indent=2, sort_keys=False, allow_nan=False)
            f.write("\n")
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _git_sha() -> str | None:
    try:
        r = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent, capture_output=True, text=True, timeout=5
        )
        return r.stdout.strip() or None if r.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def provenance(scenario_text: str) -> dict:
    """Versions, git sha and the scenario's hash (what makes a run reproducible)."""

    def ver(p: str) -> str | None:
        try:
            return metadata.version(p)
        except metadata.PackageNotFoundError:
            return None

    return {
        "package": "spacerobot-mj",
        "package_version": ver("spacerobot-mj"),
        "mujoco_version": ver("mujoco"),
        "numpy_version": ver("numpy"),
        "git_sha": _git_sha(),
        "scenario_sha256": hashlib.sha256(scenario_text.encode()).hexdigest(),
    }


class _Progress:
    """A one-line progress bar on stderr, only when it is a terminal."""

    def __init__(self, label: str):
        self.label = label
        self.on = sys.stderr.isatty()
        self.last = -1

    def start(self, sim) -> None:
        self.n = sim.n_steps

    def block(self, sim, k0: int, k1: int) -> None:
        if not self.on:
            return
        pct = (100 * k1) // self.n
        if pct != self.last:
            self.last = pct
            bar = "#" * (pct // 4)
            print(f"\r{self.label} [{bar:<25}] {pct:3d}%", end="", file=sys.stderr, flush=True)

    def close(self, sim, status: str) -> None:
        if self.on:
            print(file=sys.stderr)


def run_to_dir(
    scenario,
    controller,
    seed,
    out: Path | None,
    mcap: bool,
    video: bool,
    progress: bool = True,
    camera: str = "tracking",
):
    """Run a scenario and write its artifacts into ``out`` (if given): metrics.json (atomic),
    scenario.toml, trajectory.npz, plots/, and through the sinks run.mcap and video.mp4.
    Returns (result, metrics)."""
    from .metrics import compute_metrics
    from .plots import plot_run
    from .runner import run

    sinks = []
    if progress:
        sinks.append(_Progress(f"{scenario.name}/{controller or scenario.controller}"))
    if out is not None and (mcap or video):
        from .logging import make_sinks

        sinks.extend(make_sinks(out, scenario, mcap=mcap, video=video, camera=camera))
    result = run(scenario, controller, seed, sinks=sinks)
    metrics = compute_metrics(result)
    text = Path(scenario.source).read_text(encoding="utf-8") if Path(scenario.source).exists() else ""
    metrics["provenance"] = provenance(text)
    if out is not None:
        (out / "scenario.toml").write_text(text, encoding="utf-8")
        write_json_atomic(out / "metrics.json", metrics)
        T = result.traj.trimmed()
        arrays: dict[str, Any] = {"qpos": result.qpos, **T}
        np.savez_compressed(out / "trajectory.npz", **arrays)
        stage_times = [s.t_start for s in scenario.stages]
        if result.traj.length > 1:
            plot_run(T, out / "plots", f"{scenario.name} — {result.controller}", stage_times)
    return result, metrics
