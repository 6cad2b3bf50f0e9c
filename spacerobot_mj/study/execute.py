"""A study from file to outputs: prepare DIR, run what is missing on Dask, store rows as they arrive,
assemble results.parquet, summary.json/md, plots/. And ``rerun``: one run again with full artifacts.

DIR holds study.toml (the resolved study: every default explicit, ``scenario = "scenario.toml"``) and
scenario.toml (a copy of the study's scenario), so DIR alone rebuilds any of its runs. ``resume`` accepts
DIR only if it holds the same resolved study and scenario.
"""

from __future__ import annotations

import json
import logging
import shlex
import shutil
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path

from ..core.interrupts import Terminated
from ..core.tomlw import dumps
from ..output.progress import StudyProgress
from ..output.rundir import OutputExistsError, write_json_atomic
from .design import RunSpec, iter_design, run_spec
from .spec import Study, StudyError, file_sha256, load_study, resolved_study
from .store import RowStore
from .table import ENV_PREFIX, VOLATILE, write_parquet

__all__ = ["StudyOutcome", "run_study", "rerun", "finish", "STUDY_ARTIFACTS"]

#: what a study writes into DIR; --force removes these (only from a DIR holding a study.toml)
STUDY_ARTIFACTS = (
    "rows",
    "results.parquet",
    "summary.json",
    "summary.md",
    "plots",
    "reruns",
    "study.toml",
    "scenario.toml",
    "controllers",
)


@dataclass
class StudyOutcome:
    out: Path
    rows: int
    ran: int  # runs executed and stored by this call (the rest were stored before: --resume)
    wall_s: float
    summary: dict
    lost: int = 0  # runs interrupted on their workers: not stored, the study is short of them (--resume runs them)


def _prepare(study: Study, out: Path, resume: bool, force: bool) -> None:
    study_text = dumps(resolved_study(study))
    if out.exists() and any(out.iterdir()):
        held = out / "study.toml"
        if resume:
            if not held.exists() or not (out / "scenario.toml").exists():
                raise StudyError(f"{out}: --resume: no study.toml and scenario.toml here; is this a study directory?")
            same = (
                held.read_text(encoding="utf-8") == study_text
                and (out / "scenario.toml").read_text(encoding="utf-8") == study.scenario_text
            )
            if not same:
                changed = [c for c, f in study.controller_files.items() if _copy_of(out, c).exists()
                           and file_sha256(f) != file_sha256(_copy_of(out, c))]  # fmt: skip
                why = (
                    f"the controller file {study.controller_files[changed[0]]} changed"
                    if changed
                    else ("study.toml or scenario.toml differ")
                )
                raise StudyError(f"{out}: --resume: it holds a different study ({why}); --force starts afresh")
            return
        if not force:
            raise OutputExistsError(f"{out}: output directory is not empty; use --resume to continue or --force")
        if held.exists():
            _remove_study_files(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "scenario.toml").write_text(study.scenario_text, encoding="utf-8")
    for c, f in study.controller_files.items():  # the code the study runs, kept with its results
        _copy_of(out, c).parent.mkdir(exist_ok=True)
        shutil.copyfile(f, _copy_of(out, c))
    (out / "study.toml").write_text(study_text, encoding="utf-8")


def _copy_of(out: Path, controller: str) -> Path:
    """The study folder's copy of a controller file (``controllers/<file>.py``)."""
    return out / controller.rpartition(":")[0]


def _remove_study_files(out: Path) -> None:
    for name in STUDY_ARTIFACTS:
        p = out / name
        shutil.rmtree(p) if p.is_dir() else p.unlink(missing_ok=True)


def _row(spec: RunSpec, result: dict) -> dict:
    return {"run_id": spec.run_id, "sample": spec.sample, "controller": spec.controller, "seed": spec.seed,
            **spec.overrides, **result}  # fmt: skip


def finish(study: Study, out: Path) -> dict:
    """results.parquet, summary.json, summary.md and plots/ from the stored rows; returns the summary."""
    from .plots import plot_study
    from .summary import summarize, summary_markdown

    rows = RowStore(out).rows()
    if rows:
        write_parquet(rows, study.keys, out / "results.parquet")
    summary = summarize(rows, study) if rows else {"study": study.name, "rows": 0, "controllers": {}}
    write_json_atomic(out / "summary.json", summary)
    if rows:
        (out / "summary.md").write_text(summary_markdown(summary, study), encoding="utf-8")
        plot_study(rows, study, out / "plots", summary)
    return summary


def _again(path, out: Path, allow_code: bool) -> list[str]:
    """The command that continues the study in ``out``."""
    return [
        "spacerobot-mj",
        "study",
        str(path),
        "--out",
        str(out),
        "--resume",
        *(["--allow-code"] if allow_code else []),
    ]


def run_study(
    path: str | Path,
    out: str | Path | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    progress: bool = True,
    client=None,
    allow_code: bool = False,
) -> StudyOutcome:
    """Run a study file into ``out`` (default runs/study-<name>); see the module docstring. ``client``: an
    existing ``distributed.Client`` to use (left open) instead of ``workers``/``scheduler``. ``allow_code``: the
    study may name controller files or modules (their code runs)."""
    from .engine import ClusterError, execute, make_client

    t0 = time.perf_counter()
    study = load_study(path, allow_code)
    if workers is not None and workers < 1:
        raise StudyError(f"--workers: expected a positive number, got {workers}")
    if workers is not None and scheduler:
        raise StudyError("--workers: an external cluster (--scheduler) has the workers it has; give one of them")
    out = Path(out or f"runs/study-{study.name}")
    _prepare(study, out, resume, force)
    store = RowStore(out)
    store.create()
    store.clean_partial()
    done = store.done()
    n_pending = study.n_total - len(done)
    lost = 0
    before = store.rows() if done else []
    failed_before = sum(1 for r in before if r["success"] is not True)
    missed_before = sum(1 for r in before if r.get("spec.met") is not True)
    bar = StudyProgress(study.n_total, len(done), failed_before, enabled=progress, spec_missed_already=missed_before)
    src = str(out / "scenario.toml")
    if n_pending:
        own = client is None
        cluster = None
        if own:
            try:
                client, cluster = make_client(workers, scheduler)
            except ClusterError as exc:
                if not done:  # nothing ran: leave DIR as it was, so that the same command can be retried
                    _remove_study_files(out)
                raise StudyError(str(exc)) from None
        try:

            def on_row(spec: RunSpec, result: dict) -> None:
                row = _row(spec, result)
                store.put(row)
                bar.update(row["success"] is True, row.get("spec.met") is True)

            prefix = f"spacerobot-mj-{study.name}-{uuid.uuid4().hex[:8]}"
            specs = {c: study.spec(c, out) for c in study.controllers}  # a controller file: the folder's copy
            lost = execute(
                client, iter_design(study, done), study.scenario_text, src, specs, prefix, on_row, cluster is not None
            )
            if lost:  # runs a worker was interrupted in: not rows, the study is not complete
                print(f"{lost} run(s) were interrupted on their workers and not kept; to run them: "
                      f"{shlex.join(_again(path, out, allow_code))}", file=sys.stderr)  # fmt: skip
        except ClusterError as exc:
            raise StudyError(str(exc)) from None
        except (KeyboardInterrupt, Terminated):  # Ctrl-C or SIGTERM: the finished rows are in the store
            bar.close()
            print(f"stopping: {len(store.done())} of {study.n_total} rows kept in {out}; to continue: "
                  f"{shlex.join(_again(path, out, allow_code))}", file=sys.stderr)  # fmt: skip
            raise
        finally:
            bar.close()
            if own:
                # Shutting the cluster down drops the workers' connections: their heartbeat tracebacks are noise
                # to the user (a Ctrl-C above, or the end of the study), not a failure.
                logging.getLogger("distributed").setLevel(logging.CRITICAL)
                client.close()
                if cluster is not None:
                    cluster.close()
    summary = finish(study, out)
    return StudyOutcome(out, summary["rows"], n_pending - lost, time.perf_counter() - t0, summary, lost)


def rerun(study_dir: str | Path, run_id: int, out: str | Path | None = None, mcap: bool = True,
          video: bool = False, force: bool = False, allow_code: bool = False
          ) -> tuple[Path, dict, list[str]]:  # fmt: skip
    """Run ``run_id`` of the study in ``study_dir`` again with full artifacts into ``out`` (default
    DIR/reruns/<run_id>). Returns (out, its metric columns, the columns that differ from the stored row)."""
    from ..output.rundir import prepare_run_dir
    from .task import rerun_to_dir

    study_dir = Path(study_dir)
    if not (study_dir / "study.toml").exists():
        raise StudyError(f"{study_dir}: no study.toml; is this a study directory?")
    study = load_study(study_dir / "study.toml", allow_code)
    try:
        spec = run_spec(study, run_id)
    except IndexError as exc:
        raise StudyError(f"{study_dir}: {exc}") from None
    out = prepare_run_dir(Path(out or study_dir / "reruns" / str(run_id)), force)
    src = str(study_dir / "scenario.toml")
    metrics = rerun_to_dir(study.scenario_text, src, spec.overrides, study.spec(spec.controller, study_dir), spec.seed,
                           out, mcap, video)  # fmt: skip
    stored_path = RowStore(study_dir).path(run_id)
    differ: list[str] = []
    if stored_path.exists():
        stored = json.loads(stored_path.read_text(encoding="utf-8"))
        row = _row(spec, metrics)
        keys = (set(row) | set(stored)) - set(VOLATILE)
        differ = sorted(k for k in keys if row.get(k) != stored.get(k) and not _both_nan(row.get(k), stored.get(k)))
        if differ:
            differ = _why(study, study_dir, row, stored) + [k for k in differ if not k.startswith(ENV_PREFIX)]
    else:
        print(f"note: run {run_id} has no stored row in {study_dir} to compare with", file=sys.stderr)
    return out, metrics, differ


def _why(study: Study, study_dir: Path, row: dict, stored: dict) -> list[str]:
    """What differs between a rerun and its stored row besides the numbers: a controller copy edited since the
    study began, and the row's environment columns (package, MuJoCo, numpy and Python versions, platform, git
    revision), each as "what: then -> now"."""
    why = []
    for c in study.controller_files:
        then, now = study.recorded_sha256.get(c.rpartition(":")[0]), file_sha256(_copy_of(study_dir, c))
        if then is not None and then != now:
            why.append(f"{c.rpartition(':')[0]} edited since the study ran (sha256 {then[:12]} -> {now[:12]})")
    for k in sorted(set(row) | set(stored)):
        if k.startswith(ENV_PREFIX) and row.get(k) != stored.get(k):
            why.append(f"{k.removeprefix(ENV_PREFIX)}: {stored.get(k)} -> {row.get(k)}")
    return why


def _both_nan(a, b) -> bool:
    return isinstance(a, float) and isinstance(b, float) and a != a and b != b
