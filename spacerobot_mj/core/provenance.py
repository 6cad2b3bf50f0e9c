"""What makes a run reproducible: package versions, the git commit and the scenario file's hash."""

from __future__ import annotations

import functools
import hashlib
import platform
import subprocess
from importlib import metadata
from pathlib import Path

__all__ = ["provenance"]


def _git(*args: str) -> str | None:
    """``git args`` in the package's folder (a checkout), its output; None outside a checkout or without git."""
    try:
        r = subprocess.run(
            ["git", *args], cwd=Path(__file__).resolve().parent, capture_output=True, text=True, timeout=5
        )
        return r.stdout.strip() if r.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def _git_sha() -> str | None:
    return _git("rev-parse", "HEAD") or None


def _version(package: str) -> str | None:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


@functools.cache
def _installed() -> dict:
    """What this process runs: its versions and the package's commit, read once (~15 ms: a run's setup would
    pay it every run). Once is also right: a commit made while the process runs does not change its code."""
    return {
        "package": "spacerobot-mj",
        "package_version": _version("spacerobot-mj"),
        "mujoco_version": _version("mujoco"),
        "numpy_version": _version("numpy"),
        "python_version": platform.python_version(),
        "platform": platform.platform(terse=True),  # the OS and machine: floating point may differ across them
        "git_sha": (sha := _git_sha()),
        # uncommitted changes to the package's code, when it runs from a checkout (the revision is not all of it)
        "git_dirty": bool(_git("status", "--porcelain", "--", ".")) if sha else None,
    }


def provenance(scenario) -> dict:
    """Versions, git sha and the scenario file's hash (what makes a run reproducible)."""
    return {**_installed(), "scenario_sha256": hashlib.sha256(scenario.text().encode()).hexdigest()}
