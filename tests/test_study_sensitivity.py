"""Global sensitivity with SALib on closed-form metrics (Sobol indices and Morris effects of a linear function are
known exactly), what a metric without indices says, and a Saltelli study run end to end whose Sobol indices rank
a controller option above a key that cannot matter."""

import json
import logging

import pyarrow.parquet as pq
import pytest

from spacerobot_mj.core.tomlw import dumps
from spacerobot_mj.study import design, load_study, run_study
from spacerobot_mj.study.sensitivity import analyze, markdown
from tests.test_study_designs import TASK_PD, tiny_scenario, write

pytestmark = pytest.mark.slow  # SALib imports pandas: about a second before the first index

# y = a + 2 b with a, b uniform on [0, 1] and c not in y: Var y = 1/12 + 4/12, so S1 = ST = (0.2, 0.8, 0)
EXACT = {"a": 0.2, "b": 0.8, "c": 0.0}
CONF_FACTOR = 1.0  # the exact index lies within one 95 % half-width of the estimate (N = 256, a smooth function)


def _study(tmp_path, sampling: str, runs: int, **analysis):
    disp = {"uncertainty.carrier_mass_scale": {"uniform": [0.5, 1.5]},  # a: unit interval [0.5, 1.5]
            "uncertainty.payload_mass_scale": {"uniform": [0.5, 1.5]},  # b
            "force_limit_n": {"uniform": [10.0, 20.0]}}  # c  # fmt: skip
    return load_study(
        write(
            tmp_path,
            {
                "controllers": ["pd"],
                "sampling": sampling,
                "runs": runs,
                "seed": 3,
                "dispersions": disp,
                "analysis": {"metrics": ["y", "bad"], **analysis},
            },
        )
    )


def _rows(st):
    a, b, c = st.keys
    rows = []
    for r in design(st):
        u = {a: r.overrides[a] - 0.5, b: r.overrides[b] - 0.5, c: (r.overrides[c] - 10.0) / 10.0}  # unit intervals
        rows.append({"sample": r.sample, "status": "ok", "y": u[a] + 2.0 * u[b] + 0.0 * u[c], "bad": 1.0})
    return rows


def test_sobol_indices_of_a_linear_function(tmp_path, monkeypatch):
    monkeypatch.setattr("spacerobot_mj.study.sensitivity.metric_columns", lambda sc: None)  # y is not a metric
    st = _study(tmp_path, "saltelli", 256)
    sens = analyze(st, _rows(st))
    for key, exact in zip(st.keys, EXACT.values()):
        s = sens["y"][key]
        assert abs(s["S1"] - exact) <= CONF_FACTOR * s["S1_conf"] + 1e-9, (key, s)
        assert abs(s["ST"] - exact) <= CONF_FACTOR * s["ST_conf"] + 1e-9, (key, s)
    assert sens["bad"] == {"error": "constant (1) over the runs: no variance to apportion"}
    text = "\n".join(markdown(sens, st))
    assert text.index("`uncertainty.payload_mass_scale`") < text.index("`uncertainty.carrier_mass_scale`")
    rows = _rows(st)
    rows[3]["y"], rows[3]["status"] = None, "diverged"
    assert analyze(st, rows)["y"] == {"error": "1 of 2048 runs have no value (status diverged)"}
    assert "incomplete" in analyze(st, rows[:-1])["y"]["error"]


def test_morris_effects_of_a_linear_function(tmp_path, monkeypatch):
    monkeypatch.setattr("spacerobot_mj.study.sensitivity.metric_columns", lambda sc: None)
    st = _study(tmp_path, "morris", 10, levels=4)
    sens = analyze(st, _rows(st))["y"]
    # elementary effects per unit range are the slopes, exactly: 1, 2, 0, with no spread
    for key, slope in zip(st.keys, (1.0, 2.0, 0.0)):
        assert sens[key]["mu_star"] == pytest.approx(slope, abs=1e-12)
        assert sens[key]["sigma"] == pytest.approx(0.0, abs=1e-12)


def test_a_saltelli_study_ranks_the_option_that_matters(tmp_path):
    """TaskPD's stiffness kp against force_limit_n, which cannot change a free-space move: ST ranks kp first,
    force_limit_n gets zero; summary.json, summary.md and the bar chart carry it."""
    (tmp_path / "tiny.toml").write_text(dumps(tiny_scenario()))
    path = tmp_path / "s.toml"
    path.write_text(dumps({"name": "s", "scenario": "tiny.toml", "controllers": [TASK_PD], "sampling": "saltelli",
                           "runs": 8, "seed": 2,
                           "dispersions": {"controller.kp": {"uniform": [100.0, 900.0]},
                                           "force_limit_n": {"uniform": [40.0, 60.0]}},
                           "analysis": {"metrics": ["stages.move.errors.y_m.rms"]}}))  # fmt: skip
    from distributed import Client, LocalCluster

    with (
        LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None,
                     silence_logs=logging.ERROR) as cluster,
        Client(cluster) as client,
    ):  # fmt: skip
        res = run_study(path, tmp_path / "out", progress=False, client=client, allow_code=True)
    assert res.rows == 8 * 6
    table = pq.read_table(tmp_path / "out" / "results.parquet").to_pylist()
    assert len({r["controller.kp"] for r in table}) > 8 and len({r["force_limit_n"] for r in table}) > 8
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    # the row label of a controller file is its copy in the study's folder (docs/studies.md)
    s = summary["controllers"]["controllers/my_controller.py:TaskPD"]["sensitivity"]["stages.move.errors.y_m.rms"]
    assert s["controller.kp"]["ST"] > 0.0 and s["force_limit_n"]["ST"] == 0.0 and s["force_limit_n"]["S1"] == 0.0
    assert (tmp_path / "out" / "plots" / "sensitivity_stages.move.errors.y_m.rms.png").stat().st_size > 0
    assert "Sobol indices" in (tmp_path / "out" / "summary.md").read_text()


def test_the_bundled_sensitivity_study_of_5_2_disperses_what_robustness_5_2_does():
    """sensitivity_5_2 ranks the belief errors of robustness_5_2: the same scenario, controller and ranges."""
    sens, robust = load_study("sensitivity_5_2"), load_study("robustness_5_2")
    assert sens.dispersions == robust.dispersions and sens.controllers == robust.controllers
    assert sens.scenario_text == robust.scenario_text and sens.analysis.method == "sobol"
    assert sens.runs == sens.n_base * (2 * len(sens.dispersions) + 2)
