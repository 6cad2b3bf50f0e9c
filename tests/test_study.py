"""Studies: a strict study format; run k is always the same run; the same rows in one process, on a local
cluster and on an external scheduler whose worker is killed mid-study; resume; rerun; summary figures;
nothing listens beyond 127.0.0.1; Ctrl-C keeps the finished rows."""

import hashlib
import json
import math
import os
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import psutil
import pyarrow.parquet as pq
import pytest

from spacerobot_mj.core.tomlw import dumps
from spacerobot_mj.study import StudyError, design, load_study, parse_study, rerun, run_spec, run_study
from spacerobot_mj.study.store import RowStore
from spacerobot_mj.study.summary import summarize, wilson
from spacerobot_mj.study.table import VOLATILE
from spacerobot_mj.study.task import run_one
from tests.helpers import ENV, default_sigint

N_RUNS = 6  # per controller in the shared study: 12 rows, a few seconds on 2 workers
WILSON_TOL = 5e-4  # reference interval quoted to 3 decimals
START_TIMEOUT_S = 60  # an external scheduler/worker starts within this


def short_scenario(duration: float) -> dict:
    """A free-space move with measured impedance and a noisy wrist sensor: the run seed matters."""
    return {
        "name": "short",
        "duration_s": duration,
        "physics": {"dt_s": 0.001},
        "control": {"dt_s": 0.001, "controller": "nominal_rbf"},
        "uncertainty": {"carrier_mass_scale": 0.9, "payload_mass_scale": 1.2},
        "sensors": {"wrist_noise_n": 0.5},
        "stages": [{"name": "move", "t_start": 0.0, "t_end": duration, "impedance": "measured",
                    "X_d": {"quintic_to": [0.0, 1.6, 0.45, 2.7]}}],
    }  # fmt: skip


def study_raw(runs=N_RUNS, **changes) -> dict:
    raw = {
        "name": "t",
        "scenario": "short.toml",
        "controllers": ["nominal_rbf", "pd"],
        "runs": runs,
        "seed": 7,
        "sampling": "lhs",
        "dispersions": {
            "uncertainty.payload_mass_scale": {"uniform": [0.8, 1.2]},
            "uncertainty.carrier_mass_scale": {"normal": [1.0, 0.05]},
            "physics.dt_s": {"choice": [0.001, 0.0005]},
        },
    }
    raw.update(changes)
    return raw


def write_study(d: Path, duration=0.4, **changes) -> Path:
    d.mkdir(parents=True, exist_ok=True)
    (d / "short.toml").write_text(dumps(short_scenario(duration)))
    p = d / "study.toml"
    p.write_text(dumps(study_raw(**changes)))
    return p


def comparable(rows):
    """Rows by run_id without the columns allowed to differ between executions."""
    return {r["run_id"]: {k: v for k, v in r.items() if k not in VOLATILE} for r in rows}


def _start(cmd):
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV,
                            preexec_fn=default_sigint)  # fmt: skip


def _wait_rows(store: RowStore, n: int, proc=None, timeout=START_TIMEOUT_S) -> None:
    t0 = time.time()
    while len(store.done()) < n and (proc is None or proc.poll() is None) and time.time() - t0 < timeout:
        time.sleep(0.02)


def _listening(proc: psutil.Process) -> list:
    out = []
    for p in [proc, *proc.children(recursive=True)]:
        try:  # a worker process may exit between the listing and the look (the study is finishing)
            out += [c.laddr for c in p.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]
        except (psutil.NoSuchProcess, psutil.ZombieProcess):
            continue
    return out


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """One study executed three ways, with the faults of the bar.

    A: the CLI's default local cluster (2 workers), its listening sockets recorded, Ctrl-C after a few rows.
    B: an external ``dask scheduler`` + ``dask worker --nworkers 2`` on 127.0.0.1, one worker process
       SIGKILLed mid-study.
    A is then resumed on B's cluster.
    """
    from distributed import Client

    d = tmp_path_factory.mktemp("study")
    path = write_study(d, duration=0.8)
    out_a, out_b = d / "a", d / "b"
    a = subprocess.Popen([sys.executable, "-m", "spacerobot_mj.cli", "study", path, "--out", out_a],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
                         start_new_session=True, preexec_fn=default_sigint)  # fmt: skip
    sched = _start(["dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                    "--dashboard-address", "127.0.0.1:0"])  # fmt: skip
    procs = [a, sched]
    r: dict = {"path": path, "a": out_a, "b": out_b}
    try:
        addr, t0 = None, time.time()
        while addr is None and time.time() - t0 < START_TIMEOUT_S:
            line = sched.stdout.readline()
            if "Scheduler at:" in line:
                addr = line.split("Scheduler at:")[1].strip()
        assert addr, "the scheduler did not start"
        procs.append(_start(["dask", "worker", addr, "--nworkers", "2", "--nthreads", "1", "--host", "127.0.0.1",
                             "--no-dashboard"]))  # fmt: skip
        # A: sockets while it runs, then Ctrl-C
        _wait_rows(RowStore(out_a), 2, a)
        pa = psutil.Process(a.pid)
        r["a_children"] = pa.children(recursive=True)
        r["a_listening"] = _listening(pa)
        os.killpg(a.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
        _, r["a_err"] = a.communicate(timeout=60)
        r["a_rc"] = a.returncode
        r["a_kept"] = RowStore(out_a).rows()
        # B: external cluster, one worker killed mid-study
        client = Client(addr, timeout="30s")
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        pids = list(client.run(os.getpid).values())
        killed = {}

        def killer():
            _wait_rows(RowStore(out_b), 3)
            killed["done_before"] = len(RowStore(out_b).done())
            os.kill(pids[0], signal.SIGKILL)

        th = threading.Thread(target=killer)
        th.start()
        r["b_res"] = run_study(path, out_b, scheduler=addr, progress=False)
        th.join()
        r["killed"], r["victim"] = killed, pids[0]
        # A resumed on B's cluster
        r["a_resumed"] = run_study(path, out_a, resume=True, progress=False, client=client)
        client.close()
        yield r
    finally:
        for p in reversed(procs):  # workers first, all at once, then wait for them
            if p.poll() is None:
                p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()


# -- the format ------------------------------------------------------------------------------------
BAD = {
    "unknown key": ({"runz": 3}, "runz: unknown key (did you mean 'runs'?)"),
    "bad distribution": ({"dispersions": {"friction.kinetic_n": {"beta": [1, 2]}}}, "expected one distribution"),
    "uniform order": ({"dispersions": {"friction.kinetic_n": {"uniform": [2.0, 1.0]}}}, "needs low < high"),
    "not a scenario key": (
        {"dispersions": {"uncertainty.payload_mass": {"uniform": [0.8, 1.2]}}},
        "did you mean 'uncertainty.payload_mass_scale'",
    ),  # fmt: skip
    "not a scalar": ({"dispersions": {"initial_q_theta": {"uniform": [0.0, 1.0]}}}, "not a dispersible"),
    "seed": ({"dispersions": {"seed": {"choice": [1, 2]}}}, "set per run by the study"),
    "invalid value": ({"dispersions": {"control.dt_s": {"choice": [0.0015]}}}, "integer multiple of physics.dt_s"),
    "controller": ({"controllers": ["nominal_rbf", "nope"]}, "controllers[1]: unknown controller 'nope'"),
    "sampling": ({"sampling": "sobol"}, "sampling: must be one of random, lhs, grid, saltelli, morris"),
    "runs": ({"runs": 0}, "runs: expected an integer"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_bad_study_is_one_line(tmp_path, case):
    changes, fragment = BAD[case]
    (tmp_path / "short.toml").write_text(dumps(short_scenario(0.4)))
    with pytest.raises(StudyError) as e:
        parse_study(study_raw(**changes), "s.toml", tmp_path)
    msg = str(e.value)
    assert fragment in msg and "\n" not in msg and msg.startswith("s.toml: ")


@pytest.mark.slow
def test_cli_bad_input_and_non_empty_dir_exit_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nscenario = "insertion_constant_friction"\ncontrollers = ["pd"]\nruns = 2\n'
                   '[dispersions]\n"friction.kinetik_n" = { uniform = [8.0, 11.0] }\n')  # fmt: skip
    from spacerobot_mj.cli import main

    rc = main(["study", str(bad), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "did you mean 'friction.kinetic_n'" in err
    good = write_study(tmp_path / "g")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "keep.txt").write_text("x")
    from spacerobot_mj.output.rundir import OutputExistsError

    with pytest.raises(OutputExistsError, match="--resume"):
        run_study(good, tmp_path / "full", progress=False)  # refused before any cluster starts
    assert (tmp_path / "full" / "keep.txt").exists()
    assert main(["study", str(good), "--out", str(tmp_path / "full")]) == 2


# -- the design ------------------------------------------------------------------------------------
def test_run_k_is_always_the_same_run(tmp_path):
    for sampling in ("random", "lhs"):
        st = load_study(write_study(tmp_path / sampling, sampling=sampling))
        runs = design(st)
        assert [r.run_id for r in runs] == list(range(st.n_total))
        for k in (0, 3, st.n_total - 1):
            assert run_spec(st, k) == runs[k]  # rebuilt alone, from (study file, k)
        # paired: every controller sees the same samples; the seeds differ between samples
        assert [r.overrides for r in runs[:N_RUNS]] == [r.overrides for r in runs[N_RUNS:]]
        assert len({r.seed for r in runs[:N_RUNS]}) == N_RUNS
    # Latin hypercube: each of the n strata of a uniform holds exactly one sample
    st = load_study(tmp_path / "lhs" / "study.toml")
    u = sorted((r.overrides["uncertainty.payload_mass_scale"] - 0.8) / 0.4 for r in design(st)[:N_RUNS])
    assert [int(x * N_RUNS) for x in u] == list(range(N_RUNS))
    # random sampling: sample i does not depend on how many runs the study has
    a = design(load_study(write_study(tmp_path / "r4", sampling="random", runs=4)))
    b = design(load_study(write_study(tmp_path / "r9", sampling="random", runs=9)))
    assert [r.overrides for r in a[:4]] == [r.overrides for r in b[:4]]


# -- execution ------------------------------------------------------------------------------------
@pytest.mark.slow
def test_default_cluster_listens_on_loopback_only(study):
    assert study["a_listening"], "the cluster should have listening sockets"
    assert all(a.ip == "127.0.0.1" for a in study["a_listening"]), study["a_listening"]


@pytest.mark.slow
def test_ctrl_c_stops_cleanly_and_keeps_finished_rows(study):
    assert study["a_rc"] == 130, study["a_err"]
    assert "Traceback" not in study["a_err"] and "rows kept" in study["a_err"]
    kept = study["a_kept"]
    assert 2 <= len(kept) < 2 * N_RUNS and all(r["status"] != "interrupted" for r in kept)
    time.sleep(0.5)
    assert not [c for c in study["a_children"] if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]


@pytest.mark.slow
def test_killed_worker_every_row_exactly_once(study):
    st = load_study(study["path"])
    assert study["killed"]["done_before"] < st.n_total  # the kill happened mid-study
    assert not psutil.pid_exists(study["victim"]) or psutil.Process(study["victim"]).status() == psutil.STATUS_ZOMBIE
    rows = RowStore(study["b"]).rows()
    assert sorted(r["run_id"] for r in rows) == list(range(st.n_total))
    assert all(r["status"] == "ok" for r in rows)


@pytest.mark.slow
def test_resume_runs_only_what_is_missing_with_the_same_rows(study):
    res = study["a_resumed"]
    assert res.ran == load_study(study["path"]).n_total - len(study["a_kept"])
    # local cluster + resume on the remote one == remote cluster with a killed worker
    assert comparable(RowStore(study["a"]).rows()) == comparable(RowStore(study["b"]).rows())


@pytest.mark.slow
def test_same_numbers_in_one_process(study):
    st = load_study(study["path"])
    got = comparable(RowStore(study["b"]).rows())
    for s in design(st)[:: N_RUNS - 1]:  # a few runs in this process
        row = run_one(st.scenario_text, "x", s.overrides, s.controller, s.seed)
        assert {k: v for k, v in row.items() if k not in VOLATILE} == {
            c: got[s.run_id][c] for c in row if c in got[s.run_id]
        }
    # the seed matters (noise enters the measured impedance): same parameters, another seed, other numbers
    s = design(st)[0]
    other = run_one(st.scenario_text, "x", s.overrides, s.controller, s.seed + 1)
    assert other["stages.move.errors.x_m.max"] != got[0]["stages.move.errors.x_m.max"]


@pytest.mark.slow
def test_resume_refuses_another_study(study, tmp_path):
    with pytest.raises(StudyError, match="different study"):
        run_study(write_study(tmp_path / "other", duration=0.8, seed=8), study["a"], resume=True, progress=False)


@pytest.mark.slow
def test_outputs(study):
    out, st = study["b"], load_study(study["path"])
    table = pq.read_table(out / "results.parquet")
    cols = table.column_names
    for c in ("run_id", "controller", "seed", *st.keys, "status", "success", "spec.max_abs.y_m",
              "stages.move.errors.y_m.max", "trajectory.final_X.y_m", "wall_time_s", "worker"):  # fmt: skip
        assert c in cols, c
    assert table.num_rows == st.n_total and table.column("run_id").to_pylist() == list(range(st.n_total))
    summary = json.loads((out / "summary.json").read_text())
    for c in st.controllers:
        s = summary["controllers"][c]
        assert s["runs"] == N_RUNS and 0 <= s["success_ci95"][0] <= s["success_rate"] <= s["success_ci95"][1] <= 1
        p = s["percentiles"]["spec.max_abs.y_m"]
        assert p["p50"] <= p["p95"] <= p["max"]
    assert (out / "summary.md").read_text().startswith("# Study t")
    for f in ("errors_hist.png", "success_vs_params.png", "worst_vs_params.png"):
        assert (out / "plots" / f).stat().st_size > 0
    assert load_study(out / "study.toml").keys == st.keys  # the resolved study loads again


@pytest.mark.slow
def test_rerun_reproduces_a_row(study, tmp_path):
    # a run whose dispersed values matter: the model-based controller (its belief), the finer physics step
    st = load_study(study["path"])
    k = next(s.run_id for s in design(st) if s.controller == "nominal_rbf" and s.overrides["physics.dt_s"] == 0.0005)
    out, metrics, differ = rerun(study["b"], k, tmp_path / "rerun")
    assert differ == [] and (out / "run.mcap").stat().st_size > 0 and (out / "metrics.json").exists()
    stored = json.loads(RowStore(study["b"]).path(k).read_text())
    assert metrics["spec.max_abs.x_m"] == stored["spec.max_abs.x_m"]


def test_a_failing_run_is_a_row():
    from spacerobot_mj.core.scenario import resolve_path

    text = resolve_path("insertion_constant_friction").read_text()
    bad = run_one(text, "x", {"uncertainty.payload_mass_scale": 0.01}, "nominal_rbf", 1)  # below the loader's 0.1
    assert bad["status"] == "invalid" and "payload_mass_scale" in bad["message"] and bad["success"] is False
    raising = run_one(text.replace('controller = "nominal_rbf"', 'controller = "nominal_rbf"\noptions = { bogus = 1 }'),
                      "x", {}, "nominal_rbf", 1)  # fmt: skip
    assert raising["status"] == "error" and "bogus" in raising["message"]


def _study_of(n: int):
    """A study of ``n`` runs of one controller, random sampling over one key p (what summarize reads of it)."""

    class S:
        name, runs, seed, sampling, controllers, dispersions = "s", n, 0, "random", ("c",), ()
        keys, grid, analysis = ("p",), (), None
        scenario_text = 'name = "x"'
        scenario_path = Path("x.toml")
        n_total = n

    return S


def test_summary_figures():
    lo, hi = wilson(8, 10)
    assert abs(lo - 0.490) < WILSON_TOL and abs(hi - 0.943) < WILSON_TOL  # Wilson 95 % for 8/10

    S = _study_of(20)
    rows = [{"run_id": i, "controller": "c", "status": "ok", "success": i < 16, "p": float(i), "spec.met": True,
             **{f"spec.max_abs.{k}": 1e-5 * (i + 1) for k in ("theta0_rad", "x_m", "y_m", "theta_t_rad")}}
            for i in range(20)]  # fmt: skip
    s = summarize(rows, S)["controllers"]["c"]
    assert s["success_rate"] == 0.8 and "failure_rate_upper95" not in s
    assert [w["run_id"] for w in s["worst"][:4]] == [19, 18, 17, 16]  # failures first, worst margin first
    assert any(t.startswith("high p") for t in s["in_common"])  # the failures all have high p
    s = summarize([{**r, "success": True} for r in rows], S)["controllers"]["c"]
    assert abs(s["failure_rate_upper95"] - (1 - 0.05 ** (1 / 20))) < 1e-12


_Four = _study_of(4)  # a study of 4 runs of one controller


def _row(i: int, success: bool, spec_met: bool, max_abs: tuple, criteria_failed: str = "") -> dict:
    names = ("theta0_rad", "x_m", "y_m", "theta_t_rad")
    return {"run_id": i, "controller": "c", "status": "ok", "success": success, "spec.met": spec_met, "p": float(i),
            "criteria_failed": criteria_failed, **{f"spec.max_abs.{k}": v for k, v in zip(names, max_abs)}}  # fmt: skip


def _wilson95(k: int, n: int) -> tuple[float, float]:
    """Wilson's score interval in closed form (z = 1.959964, the two-sided 95 % normal quantile)."""
    z, p = 1.959964, k / n
    mid, half = p + z * z / (2 * n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    return (mid - half) / (1 + z * z / n), (mid + half) / (1 + z * z / n)


def test_the_spec_rate_counts_the_runs_that_met_the_spec_not_those_that_succeeded():
    """Success and spec are different verdicts: 1 of 4 runs succeeded, 3 of 4 met the spec, each a proportion with
    its own Wilson interval."""
    rows = [_row(0, True, False, (2e-3, 0, 0, 0))]
    rows += [_row(i, False, True, (1e-4, 0, 0, 0), "target") for i in (1, 2, 3)]
    s = summarize(rows, _Four)["controllers"]["c"]
    assert s["success"] == 1 and s["success_rate"] == 0.25
    assert s["success_ci95"] == pytest.approx(_wilson95(1, 4), abs=1e-5)
    assert s["spec_met"]["count"] == 3 and s["spec_met"]["rate"] == 0.75
    assert s["spec_met"]["ci95"] == pytest.approx(_wilson95(3, 4), abs=1e-5)


def test_the_spec_margin_is_the_worst_coordinate_over_its_tolerance():
    """max over theta0, x, y, theta_t of spec.max_abs / tolerance (1e-3 rad, 1e-3 m, Liu & Chen 2023, sec. 1): 2 mrad
    in theta0 with 0.5 mm in x is a margin of 2 (the spec missed twice over); 0.9 mm in y alone is 0.9."""
    from spacerobot_mj.study.summary import spec_margin

    assert spec_margin(_row(0, True, False, (2e-3, 0.5e-3, 0.0, 0.0))) == pytest.approx(2.0)
    assert spec_margin(_row(1, True, True, (0.0, 0.0, 0.9e-3, 0.0))) == pytest.approx(0.9)


def test_the_worst_runs_are_the_failures_first_each_with_what_it_missed():
    """A run that failed (its target missed, the spec met) is worse than a success that missed the spec by far: the
    failures come first whatever their margin, then the rest by margin, each with the criteria it missed."""
    rows = [_row(0, True, False, (5e-3, 0, 0, 0)), _row(1, False, True, (1e-4, 0, 0, 0), "target, in_hole"),
            _row(2, True, True, (5e-4, 0, 0, 0)), _row(3, True, True, (2e-4, 0, 0, 0))]  # fmt: skip
    w = summarize(rows, _Four)["controllers"]["c"]["worst"]
    assert [x["run_id"] for x in w] == [1, 0, 2, 3]
    assert w[0]["criteria_failed"] == "target, in_hole" and w[0]["spec_margin"] == pytest.approx(0.1)
    assert w[1]["spec_margin"] == pytest.approx(5.0) and w[1]["spec_met"] is False


@pytest.mark.slow
def test_the_embedded_cluster_takes_no_fixed_port_and_warns_of_none():
    """With 127.0.0.1:8787 (distributed's default HTTP port) taken, the study's own cluster starts without the
    "Port 8787 is already in use" warning, and every port it listens on is on the loopback address."""
    import socket
    import warnings

    from spacerobot_mj.study.engine import make_client

    taken = socket.socket()
    try:
        taken.bind(("127.0.0.1", 8787))
        taken.listen()
    except OSError:
        pass  # held by something else already: the same situation

    def listening() -> set:
        here = psutil.Process()
        procs = [here, *here.children(recursive=True)]
        return {(p.pid, c.laddr) for p in procs for c in p.net_connections("inet") if c.status == psutil.CONN_LISTEN}

    before = listening()  # whatever earlier tests of this process left listening is not the cluster's
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            client, cluster = make_client(1, None)
        try:
            assert not [w for w in caught if "already in use" in str(w.message)], [str(w.message) for w in caught]
            ports = [a for _, a in listening() - before]
            assert ports and all(a.ip == "127.0.0.1" for a in ports), ports
        finally:
            client.close()
            cluster.close()
    finally:
        taken.close()


@pytest.mark.slow
def test_sigterm_keeps_the_finished_rows_and_says_how_to_continue(tmp_path):
    """SIGTERM to a running study (a batch scheduler's stop): exit 130 as for Ctrl-C, the finished rows kept, and
    the message says how many and gives the command that resumes it."""
    path = write_study(tmp_path, duration=0.8)
    out = tmp_path / "out"
    p = _start([sys.executable, "-m", "spacerobot_mj.cli", "study", str(path), "--out", str(out), "--workers", "1"])
    try:
        _wait_rows(RowStore(out), 1, p)
        p.send_signal(signal.SIGTERM)
        text, _ = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    kept = len(RowStore(out).done())
    assert p.returncode == 130 and "Traceback" not in text, text
    assert f"{kept} of {2 * N_RUNS} rows kept in {out}" in text, text
    assert f"to continue: spacerobot-mj study {path} --out {out} --resume" in text, text


CTRL = """import numpy as np

GAIN = {gain}


class Hold:
    '''Joint-space PD on the starting pose: small, deterministic, a file of its own.'''

    def reset(self, belief, dt):
        self.q0 = None

    def compute(self, obs, ref):
        q = np.asarray(obs.q_theta, float)
        self.q0 = q.copy() if self.q0 is None else self.q0
        return GAIN * (self.q0 - q) - 2.0 * np.sqrt(GAIN) * np.asarray(obs.q_theta_dot, float)
"""


@pytest.mark.slow
def test_a_file_controller_is_found_beside_the_study_kept_in_its_folder_and_rerun_from_there(tmp_path, monkeypatch):
    """``ctrl.py:Hold`` beside the study file, the study run from another folder: the study folder keeps a copy and
    its sha256; after the original changes, `study rerun` runs the copy and matches; when the copy itself or the
    row's environment differs, the rerun names why."""
    here = tmp_path / "mine"
    here.mkdir()
    (here / "ctrl.py").write_text(CTRL.format(gain=400.0))
    path = write_study(here, duration=0.3, runs=2, controllers=["ctrl.py:Hold"])
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    with pytest.raises(StudyError, match="--allow-code"):
        load_study(path)
    res = run_study(path, elsewhere / "out", workers=1, progress=False, allow_code=True)
    out = res.out
    rows = RowStore(out).rows()
    assert len(rows) == 2 and {r["controller"] for r in rows} == {"controllers/ctrl.py:Hold"}
    assert all(r["status"] == "ok" and r["env.controller_sha256"] for r in rows), rows
    copy = out / "controllers" / "ctrl.py"
    held = tomllib.loads((out / "study.toml").read_text())
    assert copy.read_text() == CTRL.format(gain=400.0)
    assert held["controller_sha256"] == {"controllers/ctrl.py": hashlib.sha256(copy.read_bytes()).hexdigest()}
    (here / "ctrl.py").write_text(CTRL.format(gain=900.0))  # the original moves on; the folder ran its copy
    with pytest.raises(StudyError, match="controller file .*ctrl.py changed"):
        run_study(path, out, resume=True, progress=False, allow_code=True)
    _, _, differ = rerun(out, 1, out / "again", mcap=False, allow_code=True)
    assert differ == []
    copy.write_text(CTRL.format(gain=900.0))  # the copy edited
    _, _, differ = rerun(out, 1, out / "edited", mcap=False, allow_code=True)
    assert differ and differ[0].startswith("controllers/ctrl.py edited since the study ran"), differ
    copy.write_text(CTRL.format(gain=400.0))
    stored = RowStore(out).path(1)
    row = json.loads(stored.read_text())
    stored.write_text(json.dumps({**row, "env.mujoco_version": "3.9.9"}))  # as if run on another MuJoCo
    _, _, differ = rerun(out, 1, out / "other", mcap=False, allow_code=True)
    assert differ == [f"mujoco_version: 3.9.9 -> {row['env.mujoco_version']}"], differ


def _plot_rows() -> list[dict]:
    """Two controllers 300x apart in their spec errors, one of them failing at high p."""
    rows = []
    for i in range(24):
        p = 0.5 + i / 24
        for c, scale in (("a", 1.0), ("b", 300.0)):
            r = {"controller": c, "p": p, "success": c == "a" or p < 1.0}
            r.update({f"spec.max_abs.{k}": scale * 1e-5 * (1 + i / 24) for k in ("theta0_rad", "x_m", "y_m")})
            rows.append(r)
    return rows


def test_study_plots_a_log_histogram_with_its_tolerance_and_the_controllers_side_by_side():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from spacerobot_mj.study import plots

    rows = _plot_rows()
    fig, ax = plt.subplots()
    plots._hist(ax, rows, ("a", "b"), "spec.max_abs.x_m")
    assert ax.get_xscale() == "log"  # 1e-5 and 3e-3 both visible
    assert [ln.get_xdata()[0] for ln in ax.lines] == [1e-3]  # the tolerance line
    fig, ax = plt.subplots()
    few = plots._success_vs(ax, rows, ("a", "b"), "p")
    xs = [np.asarray(c.lines[0].get_xdata()) for c in ax.containers]  # one errorbar container per controller
    assert len(xs) == 2 and np.all(xs[1] > xs[0])  # side by side, b to the right of a in every bin
    assert few == 2 * plots.N_BINS  # 24 runs per controller in 6 bins: 4 a bin, each marked as fewer than 10
    plt.close("all")
