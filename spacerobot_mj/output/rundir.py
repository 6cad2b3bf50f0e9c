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

import errno
import fcntl
import os
import shutil
import sys
import time
import traceback
from pathlib import Path

from ..core.errors import OutputError
from .files import write_atomic, write_json_atomic

__all__ = [
    "LOCK_NAME",
    "OutputExistsError",
    "RUN_ARTIFACTS",
    "RunDirBusyError",
    "prepare_run_dir",
    "release_run_dirs",
    "remove_created_run_dirs",
    "write_json_atomic",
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
RUN_ARTIFACTS = (
    "metrics.json", "run.mcap", "run.mcap.part", "video.mp4", "scenario.toml", "trajectory.npz", "plots", "error.txt",
)  # fmt: skip


def prepare_run_dir(path: Path, force: bool) -> Path:
    """Create the run directory; refuse to overwrite an existing run unless ``force``, which removes the earlier
    run's artifacts (:data:`RUN_ARTIFACTS`) if the directory holds a run (its ``metrics.json``); other files
    are left alone."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputExistsError(f"{path}: exists and is not a directory")
    top = next((a for a in reversed([path, *path.parents]) if not a.exists()), None)  # the first folder made
    try:
        path.mkdir(parents=True, exist_ok=True)
    except (NotADirectoryError, FileExistsError) as exc:  # a part of the path is a file: the path is bad input
        raise OutputExistsError(f"{path}: cannot be a folder ({exc.strerror}: {exc.filename})") from None
    except OSError as exc:
        raise OutputError.of(exc, path) from None
    _lock(path)  # busy: another run took the folder (even one we made): it is theirs, left alone
    if top is not None:
        _CREATED.append(top)
    if any(p.name != LOCK_NAME for p in path.iterdir()) and not force:
        _unlock(path)
        raise OutputExistsError(f"{path}: output directory is not empty; use --force to overwrite it")
    if (path / "metrics.json").exists():  # an earlier run: its files go, others stay
        _remove_run(path)
    return path


def _remove_run(path: Path) -> None:
    """Remove the files of the run in ``path`` (:data:`RUN_ARTIFACTS`)."""
    for name in RUN_ARTIFACTS:
        p = path / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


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
    """Remove the run directories this process created that hold nothing but their lock (a command that ended on bad
    input leaves no empty folder behind); a folder with any file in it, and folders that existed before, stay."""
    release_run_dirs()
    while _CREATED:
        top = _CREATED.pop()
        if top.is_dir() and not any(p.is_file() for p in top.rglob("*")):
            shutil.rmtree(top, ignore_errors=True)


def save_result(result, out: Path, mcap: bool = True, video: bool = False, plots: bool = True,
                camera: str = "tracking", overwrite: bool = False) -> Path:  # fmt: skip
    """Write a finished run's artifacts into ``out``: metrics.json, scenario.toml, trajectory.npz, plots/ and,
    replayed from the trajectory through the same sink the CLI uses, run.mcap (``mcap``) and video.mp4 (``video``,
    rendered from the recorded qpos). A folder that holds a run already (its metrics.json) raises
    :class:`OutputExistsError` unless ``overwrite``, which first removes that run's files (:data:`RUN_ARTIFACTS`:
    no file of the earlier run is left beside the new one); other files are left alone. Raises
    :class:`~spacerobot_mj.core.errors.OutputError` for the first file that could not be written, once every other
    file is written."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputExistsError(f"{out}: exists and is not a directory")
    if (out / "metrics.json").exists():
        if not overwrite:
            raise OutputExistsError(f"{out}: holds a run already; save(..., overwrite=True) replaces it")
        _remove_run(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError.of(exc, out) from None
    errors = []
    if mcap or video:
        from . import replay_to_sinks

        try:
            replay_to_sinks(result, out, mcap=mcap, video=video, camera=camera)
        except (OSError, OutputError) as exc:
            errors.append(OutputError.of(exc, out / "run.mcap"))
    errors += write_run_files(result, out, plots=plots)
    if errors:
        raise errors[0]
    return out


def write_run_files(result, out: Path, plots: bool = True) -> list[OutputError]:
    """metrics.json, scenario.toml, trajectory.npz and plots/ of a finished run, in that order (the numbers first,
    the large files last), each written whole or not at all (:func:`write_atomic`). Returns the files that could not
    be written (:class:`~spacerobot_mj.core.errors.OutputError`); every other file is written. When the disk is too
    full for metrics.json, the logs it kept from being finished (``run.mcap.part``: incomplete) are removed to make
    room for it, the result being worth more than a partial log. If the plots fail for
    another reason (or Ctrl-C), metrics.json is rewritten with ``complete: false`` and a message saying so, and the
    error propagates."""
    traj = result.trajectory
    errors: list[OutputError] = []

    def attempt(fn, *args) -> None:
        try:
            fn(*args)
        except OutputError as exc:
            errors.append(exc)

    attempt(write_json_atomic, out / "metrics.json", result.metrics)
    if errors and errors[-1].errno in (errno.ENOSPC, errno.EDQUOT) and _drop_partial_logs(out):
        errors.pop()  # the room of the logs that could not be finished, for the result
        attempt(write_json_atomic, out / "metrics.json", result.metrics)
    attempt(write_atomic, out / "scenario.toml", lambda p: p.write_text(scenario_as_run(result), encoding="utf-8"))
    attempt(write_atomic, out / "trajectory.npz", traj.save)
    if plots and traj.length > 1:
        try:
            _plots(result, out / "plots")
        except OutputError as exc:
            errors.append(exc)
        except BaseException as exc:
            interrupted = isinstance(exc, KeyboardInterrupt | SystemExit)
            why = "interrupted" if interrupted else f"{type(exc).__name__}: {exc}; error.txt has the traceback"
            partial = {**result.metrics, "complete": False, "message": f"plots not written ({why})"}
            attempt(write_json_atomic, out / "metrics.json", partial)
            if not interrupted:
                write_error_txt(out, "".join(traceback.format_exception(exc)))
            raise
    return errors


def _drop_partial_logs(out: Path) -> list[str]:
    """Remove the ``*.part`` files in ``out`` (logs a full disk kept from being finished: incomplete, never
    renamed to their names) so that a run's metrics.json has room; the names removed."""
    removed = []
    for part in sorted(out.glob("*.part")):
        try:
            part.unlink()
            removed.append(part.name)
        except OSError:
            pass
    return removed


def write_error_txt(out: Path, text: str) -> None:
    """``out/error.txt``: the whole traceback of what ended a run early or failed its plots (best effort: an
    output that cannot be written here must not hide the error being reported)."""
    try:
        write_atomic(out / "error.txt", lambda p: p.write_text(text, encoding="utf-8"))
    except OutputError:
        pass


def scenario_as_run(result) -> str:
    """The run's scenario.toml: its scenario file as it ran, the controller, its options and the seed written in
    (``spacerobot-mj run RUN_DIR`` reruns it; a controller given as an object is named by its label only)."""
    from ..core.scenario import apply_overrides
    from ..core.tomlw import dumps

    sc, prov = result.scenario, result.trajectory.meta.get("provenance", {}).get("controller", {})
    raw = apply_overrides(sc.raw, {"seed": result.seed})
    control = dict(raw.get("control", {}))
    control["controller"] = spec = prov.get("spec", result.controller)
    if prov.get("kind") == "file" and prov.get("source"):  # found from the run folder too
        control["controller"] = f"{prov['source']}:{spec.rpartition(':')[2]}"
    options = prov.get("options")
    control.pop("options", None)
    if options:
        control["options"] = options
    raw["control"] = control
    kind = prov.get("kind", "object")
    head = [
        f"# The scenario as this run ran it ({sc.source or 'built in code'}), with its controller ({kind}),",
        "# the controller's options and the seed written in: 'spacerobot-mj run THIS_FOLDER' runs it again.",
    ]
    if kind == "object":
        head.append("# The controller was an object: its label is not a name that loads it.")
    elif kind in ("file", "module"):
        head.append(f"# The controller is code ({kind}): it runs again only with --allow-code; its sha256 as run: "
                    f"{prov.get('source_sha256')}.")  # fmt: skip
    return "\n".join(head) + "\n" + dumps(raw)


def _plots(result, folder: Path) -> None:
    from .plots import plot_run, run_context

    sc = result.scenario
    T = result.trajectory
    context = run_context(sc, result.status, float(T["t"][-1]) if T.length else 0.0)
    try:
        folder.mkdir(exist_ok=True)
    except OSError as exc:
        raise OutputError.of(exc, folder) from None
    plot_run(T, folder, f"{sc.name} — {result.controller}", [s.t_start for s in sc.stages],
             [s.name for s in sc.stages], context=context)  # fmt: skip
