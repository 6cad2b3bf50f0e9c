"""Run folders and their files: one run per folder (a lock), a finished run's files (:func:`write_run_files`) and
a finished run saved into a folder (:func:`save_result`), atomic JSON. A run written into a folder as it goes is
:func:`spacerobot_mj.output.run_to_dir.run_to_dir`.

One run, one folder: :func:`prepare_run_dir` takes an exclusive ``flock`` on ``<dir>/.lock`` (holding the
pid and the command) before it looks at the folder, so a second run started into the same folder at the same
time is refused (:class:`RunDirBusyError`, "in use by ...") instead of writing into it. The lock lives as long
as the process (the kernel drops it on any exit, even SIGKILL); :func:`release_run_dirs` removes the lock
files, and :func:`remove_created_run_dirs` the folders this process created, when the command ends on bad
input (no empty folder left behind)."""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

from ..core.trajectory import to_jsonable

__all__ = [
    "LOCK_NAME",
    "OutputExistsError",
    "RUN_ARTIFACTS",
    "RunDirBusyError",
    "prepare_run_dir",
    "release_run_dirs",
    "remove_created_run_dirs",
    "write_json_atomic",
    "to_jsonable",
    "save_result",
    "write_run_files",
]


class OutputExistsError(FileExistsError):
    """The run directory already holds a run; pass --force to overwrite."""


class RunDirBusyError(OutputExistsError):
    """Another process is writing a run into this directory."""


LOCK_NAME = ".lock"
_HELD: dict[Path, int] = {}  # run directory -> file descriptor of its locked .lock
_CREATED: list[Path] = []  # run directories this process created (removed again on bad input)


#: What a run writes into its directory; ``--force`` removes these first, so that no artifact of an
#: earlier run (a video, an MCAP the new run does not write) is left beside the new one.
RUN_ARTIFACTS = ("metrics.json", "run.mcap", "run.mcap.part", "video.mp4", "scenario.toml", "trajectory.npz", "plots")


def prepare_run_dir(path: Path, force: bool) -> Path:
    """Create the run directory; refuse to overwrite an existing run unless ``force``, which removes the earlier
    run's artifacts (:data:`RUN_ARTIFACTS`) if the directory holds a run (its ``metrics.json``); other files
    are left alone."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputExistsError(f"{path}: exists and is not a directory")
    top = next((a for a in reversed([path, *path.parents]) if not a.exists()), None)  # the first folder made
    path.mkdir(parents=True, exist_ok=True)
    _lock(path)  # busy: another run took the folder (even one we made): it is theirs, left alone
    if top is not None:
        _CREATED.append(top)
    if any(p.name != LOCK_NAME for p in path.iterdir()) and not force:
        _unlock(path)
        raise OutputExistsError(f"{path}: output directory is not empty; use --force to overwrite it")
    earlier_run = (path / "metrics.json").exists()
    for name in RUN_ARTIFACTS if earlier_run else ():
        p = path / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()
    return path


def _lock(path: Path) -> None:
    """Take the folder's lock or raise :class:`RunDirBusyError` naming its holder."""
    if path in _HELD:
        return
    lock = path / LOCK_NAME
    while True:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = _holder(fd)
            os.close(fd)
            raise RunDirBusyError(
                f"{path}: in use by {holder or 'another run'}; wait for it or choose another --out"
            ) from None
        try:  # the holder before us may have removed the file between our open and our lock: lock the new one
            same = os.fstat(fd).st_ino == os.stat(lock).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    command = " ".join(["spacerobot-mj", *sys.argv[1:3]]) if sys.argv else "python"
    os.ftruncate(fd, 0)
    os.write(fd, f"pid {os.getpid()} ({command})\n".encode())
    _HELD[path] = fd


def _holder(fd: int) -> str:
    """Who holds the lock, as it wrote in the file. A holder writes right after it takes the lock: one that has
    just taken it may not have yet, so an empty file is read again for up to 1 s."""
    for _ in range(100):
        holder = os.pread(fd, 300, 0).decode(errors="replace").strip()
        if holder:
            return holder
        time.sleep(0.01)
    return ""


def _unlock(path: Path) -> None:
    fd = _HELD.pop(path, None)
    if fd is not None:
        (path / LOCK_NAME).unlink(missing_ok=True)  # before the unlock: a waiter then re-opens a fresh file
        os.close(fd)


def release_run_dirs() -> None:
    """Unlock every run directory this process holds and remove their lock files (end of a command)."""
    for path in list(_HELD):
        _unlock(path)


def remove_created_run_dirs() -> None:
    """Remove the run directories this process created, with what is in them (a command that ended on bad
    input leaves no folder behind); directories that existed before are left alone."""
    release_run_dirs()
    while _CREATED:
        shutil.rmtree(_CREATED.pop(), ignore_errors=True)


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


def save_result(result, out: Path, mcap: bool = True, video: bool = False, plots: bool = True,
                camera: str = "tracking") -> Path:  # fmt: skip
    """Write a finished run's artifacts into ``out``: metrics.json (atomic), scenario.toml, trajectory.npz,
    plots/ and, replayed from the trajectory through the same sink the CLI uses, run.mcap (``mcap``) and
    video.mp4 (``video``, rendered from the recorded qpos)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if mcap or video:
        from . import replay_to_sinks

        replay_to_sinks(result, out, mcap=mcap, video=video, camera=camera)
    write_run_files(result, out, plots=plots)
    return out


def write_run_files(result, out: Path, plots: bool = True) -> None:
    """scenario.toml, trajectory.npz, metrics.json (atomic) and plots/ of a finished run. metrics.json is written
    before the plots (a run's numbers are never lost to a plotting failure or a Ctrl-C); if the plots do not
    complete, it is rewritten with ``complete: false`` and a message saying so, and the error propagates."""
    sc, traj = result.scenario, result.trajectory
    (out / "scenario.toml").write_text(sc.text(), encoding="utf-8")
    traj.save(out / "trajectory.npz")
    write_json_atomic(out / "metrics.json", result.metrics)
    try:
        if plots and traj.length > 1:
            from .plots import plot_run

            plot_run(traj, out / "plots", f"{sc.name} — {result.controller}", [s.t_start for s in sc.stages],
                     [s.name for s in sc.stages])  # fmt: skip
    except BaseException as exc:
        why = "interrupted" if isinstance(exc, KeyboardInterrupt | SystemExit) else type(exc).__name__
        partial = {**result.metrics, "complete": False, "message": f"plots not written ({why})"}
        write_json_atomic(out / "metrics.json", partial)
        raise
