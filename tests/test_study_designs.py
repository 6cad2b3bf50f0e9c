"""Grids and SALib designs: the run set a study file makes, which run is which, and one line for a bad table."""

import importlib
import itertools
import logging
import math
import shutil

import numpy as np
import pytest

from spacerobot_mj.core.tomlw import dumps
from spacerobot_mj.study import StudyError, design, engine, load_study, parse_study, run_spec
from spacerobot_mj.study.design import iter_design
from spacerobot_mj.study.spec import resolved_study
from tests.helpers import ROOT

TASK_PD = f"{ROOT / 'examples' / 'my_controller.py'}:TaskPD"


def tiny_scenario() -> dict:
    return {"name": "tiny", "duration_s": 0.05, "physics": {"dt_s": 0.001},
            "control": {"dt_s": 0.001, "controller": "nominal_rbf"},
            "stages": [{"name": "move", "t_start": 0.0, "t_end": 0.05, "impedance": "measured",
                        "X_d": {"quintic_to": [0.0, 1.6, 0.45, 2.7]}}]}  # fmt: skip


def write(tmp_path, study: dict):
    (tmp_path / "tiny.toml").write_text(dumps(tiny_scenario()))
    p = tmp_path / "study.toml"
    p.write_text(dumps({"name": "d", "scenario": "tiny.toml", **study}))
    return p


GRID = {"controllers": ["nominal_rbf", "pd"], "sampling": "grid", "seed": 4,
        "grid": {"sensors.delay_s": [0.0, 0.002], "uncertainty.payload_mass_scale": {"linspace": [0.5, 2.0, 4]},
                 "stages.move.settle_s": [0.0, 0.01, 0.02]}}  # fmt: skip
SALTELLI = {"controllers": [TASK_PD], "sampling": "saltelli", "runs": 8, "seed": 5,
            "dispersions": {"controller.kp": {"uniform": [100.0, 900.0]}, "force_limit_n": {"normal": [50.0, 2.0]},
                            "sensors.wrist_force.bias_n[0]": {"choice": [0.0, 0.5]}},
            "analysis": {"metrics": ["stages.move.errors.y_m.rms"]}}  # fmt: skip


# -- grids ---------------------------------------------------------------------------------------------
def test_a_grid_is_the_product_of_its_axes_crossed_with_the_controllers(tmp_path):
    st = load_study(write(tmp_path, GRID))
    axes = [[0.0, 0.002], [0.5, 1.0, 1.5, 2.0], [0.0, 0.01, 0.02]]
    assert st.runs == 24 and st.n_total == 48 and st.keys == tuple(GRID["grid"])
    runs = design(st)
    points = [tuple(r.overrides.values()) for r in runs[: st.runs]]
    assert points == list(itertools.product(*axes))  # the file's order, the last axis fastest
    assert [r.overrides for r in runs[st.runs :]] == [r.overrides for r in runs[: st.runs]]  # paired
    assert [r.controller for r in runs] == ["nominal_rbf"] * 24 + ["pd"] * 24
    assert len({r.seed for r in runs[: st.runs]}) == st.runs and run_spec(st, 30) == runs[30]
    # the resolved study (linspace written out) is the same study
    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "tiny.toml").write_text(dumps(tiny_scenario()))
    again = tmp_path / "r" / "study.toml"
    again.write_text(dumps(resolved_study(st, "tiny.toml")))
    assert design(load_study(again)) == runs


def test_a_huge_study_builds_a_run_only_when_it_is_taken(tmp_path, monkeypatch):
    """A million samples (the most a study takes) for two controllers: one run is rebuilt alone, and the runs
    come sample by sample (sample i for each controller, then sample i + 1), each the run its id names. Built
    eagerly, either would first draw every sample (2 min, measured before)."""
    disp = {"force_limit_n": {"uniform": [40.0, 60.0]}}
    st = load_study(write(tmp_path, {"controllers": ["nominal_rbf", "pd"], "sampling": "random", "runs": 10**6,
                                     "seed": 9, "dispersions": disp}))  # fmt: skip
    n = st.runs
    module = importlib.import_module("spacerobot_mj.study.design")  # the module (the package's design is its function)
    calls = []
    seed = module.sample_seed
    monkeypatch.setattr(module, "sample_seed", lambda *a: calls.append(a) or seed(*a))
    first = list(itertools.islice(iter_design(st), 4))
    assert len(calls) == 2  # two samples drawn, not a million
    assert [r.run_id for r in first] == [0, n, 1, n + 1]
    assert all(run_spec(st, r.run_id) == r for r in first)
    last = run_spec(st, 2 * n - 1)
    assert last.controller == "pd" and last.sample == n - 1 and 40.0 <= last.overrides["force_limit_n"] <= 60.0
    skipped = list(itertools.islice(iter_design(st, skip={0, n, 1}), 2))
    assert [r.run_id for r in skipped] == [n + 1, 2]


def test_a_study_keeps_a_window_of_runs_in_flight(tmp_path, monkeypatch):
    """With a window of 2, run k arrives when min(2 + k, N) runs have been handed to the cluster: a refill per
    finished run, never all N at once, and every run comes back."""
    monkeypatch.setattr(engine, "MIN_IN_FLIGHT", 2)
    monkeypatch.setattr(engine, "IN_FLIGHT_PER_THREAD", 1)
    st = load_study(write(tmp_path, {"controllers": ["pd"], "sampling": "random", "runs": 5, "seed": 3,
                                     "dispersions": {"force_limit_n": {"uniform": [40.0, 60.0]}}}))  # fmt: skip
    from distributed import Client, LocalCluster

    submitted, seen = [], []
    with (
        LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                     silence_logs=logging.ERROR) as cluster,
        Client(cluster) as client,
    ):  # fmt: skip
        submit = client.submit
        monkeypatch.setattr(client, "submit", lambda *a, **k: submitted.append(k["key"]) or submit(*a, **k))
        engine.execute(client, iter_design(st), st.scenario_text, str(tmp_path / "tiny.toml"), {"pd": "pd"}, "w",
                       lambda spec, row: seen.append((spec.run_id, row["status"], len(submitted))))  # fmt: skip
    assert sorted(r for r, _, _ in seen) == list(range(5)) and {s for _, s, _ in seen} == {"ok"}
    assert [k for _, _, k in seen] == [min(2 + k, 5) for k in range(1, 6)]


BAD_GRIDS = {
    "runs given": ({"runs": 3}, "runs: a grid study runs the product"),
    "dispersions too": ({"dispersions": {"force_limit_n": {"uniform": [40.0, 60.0]}}}, "dispersions: a grid study"),
    "no axes": ({"grid": {}}, "grid: expected a table of axes"),
    "bad linspace": ({"grid": {"force_limit_n": {"linspace": [60.0, 40.0, 3]}}}, "needs lo < hi"),
    "linspace count": ({"grid": {"force_limit_n": {"linspace": [40.0, 60.0, 2.5]}}}, "an integer >= 1"),
    "repeated value": ({"grid": {"force_limit_n": [40.0, 40.0]}}, "values must be distinct"),
    "invalid value": ({"grid": {"sensors.delay_s": [0.0, 0.0015]}}, "value 0.0015 gives an invalid scenario"),
    "unknown key": ({"grid": {"sensors.delay": [0.0]}}, "did you mean 'sensors.delay_s'"),
    "grid without grid sampling": ({"sampling": "lhs", "runs": 2}, "grid: only a study with sampling = 'grid'"),
}


@pytest.mark.parametrize("case", BAD_GRIDS)
def test_a_bad_grid_is_one_line(tmp_path, case):
    changes, fragment = BAD_GRIDS[case]
    raw = {**GRID, **changes}
    with pytest.raises(StudyError) as e:
        parse_study({"name": "d", "scenario": "tiny.toml", **raw}, "s.toml", _dir(tmp_path))
    assert fragment in str(e.value) and "\n" not in str(e.value), str(e.value)


def _dir(tmp_path):
    (tmp_path / "tiny.toml").write_text(dumps(tiny_scenario()))
    return tmp_path


# -- SALib designs --------------------------------------------------------------------------------------
@pytest.mark.slow  # SALib imports pandas: about a second
def test_saltelli_and_morris_designs(tmp_path):
    st = load_study(write(tmp_path, SALTELLI), allow_code=True)
    assert st.runs == 8 * (2 * 3 + 2) and st.n_base == 8
    runs = design(st)
    assert (
        run_spec(st, 17) == runs[17] and design(load_study(tmp_path / "study.toml", allow_code=True)) == runs
    )  # reproducible
    kp = np.array([r.overrides["controller.kp"] for r in runs])
    assert ((100.0 <= kp) & (kp <= 900.0)).all() and np.unique(kp).size > 8
    assert {r.overrides["sensors.wrist_force.bias_n[0]"] for r in runs} == {0.0, 0.5}
    first = load_study(
        write(tmp_path, {**SALTELLI, "analysis": {**SALTELLI["analysis"], "second_order": False}}), allow_code=True
    )
    assert first.runs == 8 * (3 + 2)
    # Saltelli's blocks of D + 2 rows: A, then A with key j from B (AB_j) for each j, then B
    runs, dims = design(first), len(first.keys)
    for b in range(first.n_base):
        A = runs[b * (dims + 2)].overrides
        for j, key in enumerate(first.keys):
            AB = runs[b * (dims + 2) + 1 + j].overrides
            assert all(AB[k] == A[k] for k in first.keys if k != key), (b, key)
    morris = {**SALTELLI, "sampling": "morris", "runs": 5,
              "dispersions": {**SALTELLI["dispersions"], "force_limit_n": {"uniform": [40.0, 60.0]}},
              "analysis": {"metrics": SALTELLI["analysis"]["metrics"], "levels": 4}}  # fmt: skip
    st = load_study(write(tmp_path, morris), allow_code=True)
    assert st.runs == 5 * (3 + 1) and st.analysis.method == "morris"
    # a Morris trajectory moves one key one step at a time: consecutive runs differ in one key
    runs = design(st)
    for a, b in zip(runs[:3], runs[1:4]):
        assert sum(a.overrides[k] != b.overrides[k] for k in st.keys) == 1


BAD_SALIB = {
    "not a power of 2": ({"runs": 10}, "needs N a power of 2, got 10 (try 8 or 16)"),
    "no analysis": ({"analysis": None}, "analysis: sampling = 'saltelli' needs an [analysis] table"),
    "method": ({"analysis": {"method": "morris", "metrics": ["success"]}}, "is analysed by 'sobol'"),
    "metric typo": (
        {"analysis": {"metrics": ["stages.move.errors.y_m.rmss"]}},
        "not a metric column of results.parquet (did you mean 'stages.move.errors.y_m.rms'?)",
    ),  # fmt: skip
    "morris setting": ({"analysis": {"metrics": ["success"], "levels": 4}}, "analysis.levels: not a setting of sobol"),
    "no dispersion": ({"dispersions": {}}, "needs at least one dispersed key"),
    "analysis of an lhs study": ({"sampling": "lhs"}, "analysis: only a 'saltelli' or 'morris' study has one"),
    "morris normal": ({"sampling": "morris", "analysis": {"metrics": ["success"]}}, "give a uniform or a choice"),
}


@pytest.mark.parametrize("case", BAD_SALIB)
def test_a_bad_sensitivity_study_is_one_line(tmp_path, case):
    changes, fragment = BAD_SALIB[case]
    raw = {k: v for k, v in {**SALTELLI, **changes}.items() if v is not None}
    with pytest.raises(StudyError) as e:
        parse_study({"name": "d", "scenario": "tiny.toml", **raw}, "s.toml", _dir(tmp_path), allow_code=True)
    assert fragment in str(e.value) and "\n" not in str(e.value), str(e.value)


@pytest.mark.slow  # SALib imports pandas: about a second
def test_the_resolved_study_of_every_sampling_loads_to_the_same_runs(tmp_path):
    lhs = {"controllers": ["pd"], "runs": 3, "sampling": "lhs",
           "dispersions": {"force_limit_n": {"uniform": [40.0, 60.0]}}}  # fmt: skip
    for i, study in enumerate((SALTELLI, GRID, lhs)):
        d = tmp_path / str(i)
        d.mkdir()
        st = load_study(write(d, study), allow_code=True)  # SALTELLI runs TaskPD, a file
        (d / "resolved.toml").write_text(dumps(resolved_study(st, "tiny.toml")))
        for label, f in st.controller_files.items():  # the resolved study names a study folder's copies
            (d / label.rpartition(":")[0]).parent.mkdir(exist_ok=True)
            shutil.copyfile(f, d / label.rpartition(":")[0])
        again = load_study(d / "resolved.toml", allow_code=True)
        assert design(again) == design(st) and again.analysis == st.analysis and not math.isnan(again.runs)


@pytest.mark.slow
def test_a_run_interrupted_on_its_worker_is_not_a_row_and_the_study_says_so(tmp_path, monkeypatch, capsys):
    """A worker interrupted mid-run returns status interrupted: not stored, and the study names how many and the
    --resume command instead of finishing silently short."""
    from spacerobot_mj.study import run_study, task
    from spacerobot_mj.study.design import sample_seed

    path = write(tmp_path, {"controllers": ["pd"], "sampling": "random", "runs": 3, "seed": 3,
                            "dispersions": {"force_limit_n": {"uniform": [40.0, 60.0]}}})  # fmt: skip
    real, lost = task.run_one, sample_seed(3, 1)

    def run_one(text, src, overrides, controller, seed):
        return {"status": task.STATUS_INTERRUPTED, "success": False} if seed == lost else real(
            text, src, overrides, controller, seed)  # fmt: skip

    monkeypatch.setattr(task, "run_one", run_one)
    from distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                     silence_logs=logging.ERROR) as cluster,
        Client(cluster) as client,
    ):  # fmt: skip
        res = run_study(path, tmp_path / "out", progress=False, client=client)
    assert res.rows == 2 and res.ran == 2 and res.lost == 1
    err = capsys.readouterr().err
    assert "1 run(s) were interrupted on their workers and not kept" in err and "--resume" in err
