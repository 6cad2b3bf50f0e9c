"""Executing a study's runs on Dask.

By default an embedded ``LocalCluster``: one single-threaded worker process per core (MuJoCo, the numba
kernels and numpy hold the GIL for most of a run, so threads would serialise), bound to 127.0.0.1, no
dashboard. ``scheduler="tcp://HOST:PORT"`` uses an existing cluster instead. Every worker warms the
kernels once (a worker plugin, so a worker restarted after a crash warms too) before its first task.

Runs are submitted as tasks with one key each, a window of them in flight (refilled as each finishes), and
consumed in completion order; nothing reproducible
depends on that order. A worker that dies is restarted by its nanny and the scheduler reruns its tasks
elsewhere (``distributed.scheduler.allowed-failures`` bounds how often); a run that kills every worker it
lands on becomes a row with status ``worker_died``.
"""

from __future__ import annotations

import itertools
import logging
import os
import signal
import threading
from collections.abc import Callable, Iterable

from distributed.diagnostics.plugin import WorkerPlugin

from .design import RunSpec

__all__ = ["ClusterError", "WarmUp", "execute", "make_client", "THREAD_ENV"]

#: BLAS/OpenMP pools pinned to one thread per worker: two workers on two cores each spawning threads are slower
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}
STATUS_WORKER_DIED = "worker_died"
#: runs in flight: at least this many, or this many per worker thread of the cluster
MIN_IN_FLIGHT, IN_FLIGHT_PER_THREAD = 256, 4


class ClusterError(RuntimeError):
    """The cluster cannot be reached or its workers cannot run the study's task (one line)."""


class WarmUp(WorkerPlugin):
    """A Dask worker plugin: load (or compile once) the kernels of the study's controllers at worker start."""

    name = "spacerobot-mj-warm-up"

    def __init__(self, scenario_text: str, src: str, controllers: tuple[str, ...], ignore_sigint: bool = False):
        self.args = (scenario_text, src, controllers)
        self.ignore_sigint = ignore_sigint

    def setup(self, worker) -> None:
        from .task import warm_up

        if self.ignore_sigint:  # also a worker its nanny restarted after a crash
            _ignore_sigint()
        warm_up(*self.args)


def _ignore_sigint():
    """SIGINT ignored in this process (main thread only); returns the previous handler or None.

    The embedded cluster's workers ignore Ctrl-C: a terminal sends it to the whole process group, and the
    study process alone stops them (closing the cluster) after keeping every finished row.
    """
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.signal(signal.SIGINT, signal.SIG_IGN)


def make_client(workers: int | None, scheduler: str | None):
    """(client, cluster or None): an embedded LocalCluster on 127.0.0.1, or a client of ``scheduler``."""
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"--scheduler: cannot reach a Dask scheduler at {scheduler}: {exc}") from None
    for k, v in THREAD_ENV.items():
        os.environ.setdefault(k, v)  # inherited by the worker processes
    import dask

    saved = _ignore_sigint()  # inherited by the worker processes started now
    try:
        # the statistical profiler samples every worker's stack every 10 ms: nobody reads it here
        with dask.config.set({"distributed.worker.profile.enabled": False}):
            cluster = LocalCluster(
                n_workers=workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",  # scheduler, workers and nannies listen on the loopback address only
                dashboard_address=None,  # no dashboard; its HTTP routes (health) still listen, on a free port of
                # 127.0.0.1: at the default 8787 a second study (or anything there) got "Port 8787 is already in use"
                scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                silence_logs=logging.ERROR,
            )
    finally:
        if saved is not None:
            signal.signal(signal.SIGINT, saved)
    return Client(cluster), cluster


def execute(
    client,
    runs: Iterable[RunSpec],
    scenario_text: str,
    src: str,
    controllers: dict[str, str],
    key_prefix: str,
    on_row: Callable[[RunSpec, dict], None],
    local: bool = False,
) -> int:
    """Run every RunSpec on the client's cluster; ``on_row(spec, row)`` for each finished run as it arrives.
    ``controllers``: each run's controller name -> what the run API loads for it (:meth:`Study.spec`).

    ``local``: the cluster is the embedded one (its workers ignore SIGINT, see :func:`_ignore_sigint`).
    Rows with status ``interrupted`` (the worker was interrupted mid-run) are not handed on: the run did not
    finish, a resumed study reruns it. Returns how many runs came back so.
    """
    from distributed import as_completed
    from distributed.scheduler import KilledWorker

    from .task import STATUS_INTERRUPTED, run_one

    try:
        client.register_plugin(WarmUp(scenario_text, src, tuple(controllers.values()), ignore_sigint=local))
    except Exception as exc:  # noqa: BLE001 - whatever a worker raised: one line, the study does not start
        msg = " ".join(f"{type(exc).__name__}: {exc}".split())
        hint = "is spacerobot-mj installed there?"
        raise ClusterError(f"the cluster's workers cannot run a study ({msg}); {hint}") from None

    def submit(spec: RunSpec):
        f = client.submit(
            run_one, scenario_text, src, spec.overrides, controllers[spec.controller], spec.seed,
            key=f"{key_prefix}-{spec.run_id}", pure=False,
        )  # fmt: skip
        futures[f.key] = (f, spec)
        return f

    # A window of runs in flight, refilled as each finishes: a study of a million runs neither builds every
    # run's spec nor hands the scheduler a million tasks at once; the workers never wait for work.
    specs = iter(runs)
    futures: dict = {}
    window = max(MIN_IN_FLIGHT, IN_FLIGHT_PER_THREAD * _threads(client))
    done = as_completed([submit(s) for s in itertools.islice(specs, window)])
    interrupted = 0
    try:
        for f in done:
            _, spec = futures.pop(f.key)
            try:
                row = f.result()
            except KilledWorker as exc:
                row = {"status": STATUS_WORKER_DIED, "message": " ".join(str(exc).split()), "success": False}
            f.release()
            for nxt in itertools.islice(specs, 1):
                done.add(submit(nxt))
            if row.get("status") == STATUS_INTERRUPTED:
                interrupted += 1
                continue
            on_row(spec, row)
    finally:
        if futures:
            client.cancel([f for f, _ in futures.values()], force=True)
    return interrupted


def _threads(client) -> int:
    """The cluster's worker threads now (at least 1)."""
    try:
        return max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values()))
    except Exception:  # noqa: BLE001 - an info call that fails only sizes the window
        return 1
