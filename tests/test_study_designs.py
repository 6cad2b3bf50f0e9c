"""Grids: the run set a study file makes, which run is which, and one line for a bad table."""

import itertools

import pytest

from spacerobot_mj.core.tomlw import dumps
from spacerobot_mj.study import StudyError, design, load_study, parse_study, run_spec
from spacerobot_mj.study.spec import resolved_study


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


def test_the_resolved_study_of_every_sampling_loads_to_the_same_runs(tmp_path):
    lhs = {"controllers": ["pd"], "runs": 3, "sampling": "lhs",
           "dispersions": {"force_limit_n": {"uniform": [40.0, 60.0]}}}  # fmt: skip
    for i, study in enumerate((GRID, lhs)):
        d = tmp_path / str(i)
        d.mkdir()
        st = load_study(write(d, study))
        (d / "resolved.toml").write_text(dumps(resolved_study(st, "tiny.toml")))
        again = load_study(d / "resolved.toml")
        assert design(again) == design(st) and again.runs == st.runs
