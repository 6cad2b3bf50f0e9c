"""The jam map: the class of a clearance-hole run from its row's columns, the map of a two-axis grid and what a grid
study of the clearance hole writes."""

import json

import pytest

from spacerobot_mj.controllers import REGISTRY
from spacerobot_mj.core.tomlw import dumps
from spacerobot_mj.study import StudyError, design, jam_map, load_study
from spacerobot_mj.study.execute import finish
from spacerobot_mj.study.store import RowStore
from tests.helpers import ROOT

HOLE = {"clearance": 0.01, "mu": 0.3, "tilt_rad": 0.0}  # c/μ = 0.0333 rad
WEDGE_TILT = 0.04  # above c/μ
NO_WEDGE_TILT = 0.02


def row(success=False, status="ok", free=1.0, one=0.0, two=0.0, jammed=0.0, **cols) -> dict:
    shares = {"free": free, "one-point": one, "two-point": two, "jammed": jammed}
    return {"success": success, "status": status, **{f"contact_states.{k}": v for k, v in shares.items()}, **cols}


CASES = {
    "success, two-point on the way": (row(True, two=0.05), "success", True),
    "diverged": (row(status="diverged"), "error", False),
    "invalid parameters": (row(status="invalid", free=None), "error", False),
    "over the force limit on the chamfer": (row(status="force_limit", one=0.02), "jammed", False),
    "two-point, pushed, not moving, lambda > 1": (
        row(two=0.2, jammed=0.01, **{"hole.tilt_rad": NO_WEDGE_TILT}),
        "jammed",
        True,
    ),  # fmt: skip
    "two-point, stuck, tilt above c/mu": (row(two=0.01, jammed=0.3, **{"hole.tilt_rad": -WEDGE_TILT}), "wedged", True),
    "over the force limit in two-point, tilt above c/mu": (
        row(status="force_limit", two=0.1, **{"hole.tilt_rad": WEDGE_TILT}),
        "wedged",
        True,
    ),  # fmt: skip
    "the row's lower mu: c/mu above the tilt": (
        row(two=0.01, jammed=0.3, **{"hole.tilt_rad": WEDGE_TILT, "hole.mu": 0.1}),
        "jammed",
        True,
    ),  # fmt: skip
    "in the hole over the force limit, a step in state 3, tilt above c/mu": (
        row(two=0.1, jammed=0.003, criteria_failed="force_limit", **{"hole.tilt_rad": WEDGE_TILT}),
        "inserted",
        True,
    ),  # fmt: skip
    "in at the depth but beside the hole on the way": (
        row(two=0.1, jammed=0.003, criteria_failed="force_limit, in_hole", **{"hole.tilt_rad": WEDGE_TILT}),
        "wedged",
        True,
    ),  # fmt: skip
    "stopped at the force limit, only the force limit failed: not inserted": (
        row(status="force_limit", one=0.02, criteria_failed="force_limit"),
        "jammed",
        False,
    ),  # fmt: skip
    "stopped at the force limit is never inserted": (
        row(status="force_limit", one=0.02, criteria_failed="status, target, force_limit"),
        "jammed",
        False,
    ),  # fmt: skip
    "two-point, not stuck, short": (row(two=0.1, criteria_failed="target"), "two-point", True),
    "stalled on the chamfer below the limit": (row(one=0.4), "missed", False),
}


@pytest.mark.parametrize("case", CASES)
def test_the_class_of_a_run(case):
    r, cls, two = CASES[case]
    assert jam_map.classify(r, HOLE) == cls and jam_map.two_point_reached(r) is two


def test_the_map_of_a_grid():
    class Axis:
        def __init__(self, key, values):
            self.key, self.values = key, values

    class Study:
        grid = (Axis("hole.lateral_offset_m", (0.0, 0.001)), Axis("hole.tilt_rad", (0.0, 0.02, 0.04)))

    # sample s = i * 3 + j for offset i, tilt j (itertools.product, the last axis fastest)
    rows = [{**row(True), "sample": 0}, {**row(two=0.1), "sample": 1}, {**row(status="force_limit"), "sample": 5}]
    m = jam_map.grid_map(rows, Study, HOLE)
    assert m["cells"] == [["success", None], ["two-point", None], [None, "jammed"]]
    assert m["two_point"] == [[False, None], [True, None], [None, False]]
    text = "\n".join(jam_map.markdown(m))
    assert "| 0 | ok | – |" in text and "| 20 | 2-pt² | – |" in text and "| 40 | – | jam |" in text
    counts = jam_map.outcomes(rows, HOLE)
    assert counts["classes"]["success"] == 1 and sum(counts["classes"].values()) == 3
    assert counts["two_point_reached"] == 1


@pytest.mark.slow
def test_a_clearance_grid_study_writes_its_map(tmp_path):
    """finish() on stored rows: summary.json's outcomes and map, summary.md's table, plots/jam_map.png."""
    from spacerobot_mj.core.scenario import resolve_path

    (tmp_path / "c.toml").write_text(resolve_path("insertion_clearance").read_text())
    (tmp_path / "s.toml").write_text(dumps({"name": "j", "scenario": "c.toml", "controllers": ["pd", "rbf_ff"],
                                            "sampling": "grid", "grid": {"hole.lateral_offset_m": [0.0, 0.001],
                                                                         "hole.tilt_rad": [0.0, 0.04]}}))  # fmt: skip
    st = load_study(tmp_path / "s.toml")
    store = RowStore(tmp_path / "out")
    store.create()
    outcomes = [row(True), row(two=0.1, jammed=0.2), row(status="force_limit", one=0.1), row(one=0.3)]
    for spec, r in zip(design(st), outcomes * 2):
        store.put({"run_id": spec.run_id, "sample": spec.sample, "controller": spec.controller, **spec.overrides, **r})
    summary = finish(st, tmp_path / "out")
    s = summary["controllers"]["pd"]
    assert s["map"]["cells"] == [["success", "jammed"], ["wedged", "missed"]]
    assert s["outcomes"]["classes"]["wedged"] == 1 and set(summary["outcome_classes"]) == set(jam_map.CLASSES)
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["controllers"]["rbf_ff"]["map"] == s["map"]
    assert "| 40 | wedge² | miss |" in (tmp_path / "out" / "summary.md").read_text()
    assert (tmp_path / "out" / "plots" / "jam_map.png").stat().st_size > 0


def test_the_bundled_jam_map_runs_taskpd_only_with_consent(monkeypatch):
    """studies/jam_map.toml: offset 0 to past gap and chamfer by tilt 0 to past c/mu, every bundled controller and
    TaskPD (a file: refused without allow_code, as every file controller of a study is)."""
    monkeypatch.chdir(ROOT)  # TaskPD is named relative to the repository's root
    with pytest.raises(StudyError, match="--allow-code"):
        load_study("jam_map")
    st = load_study("jam_map", allow_code=True)
    axes = {a.key: a.values for a in st.grid}
    gap_and_chamfer = 0.01 * 0.01 + 0.001  # [m] c x the plug's 10 mm radius, and the 1 mm chamfer
    assert min(axes["hole.lateral_offset_m"]) == 0.0 and max(axes["hole.lateral_offset_m"]) > gap_and_chamfer
    assert min(axes["hole.tilt_rad"]) == 0.0 and max(axes["hole.tilt_rad"]) > 0.01 / 0.3  # past c/mu: wedging
    assert set(st.controllers) == set(REGISTRY) | {"controllers/my_controller.py:TaskPD"}
    assert st.runs == 81 and st.n_total == 81 * len(st.controllers)
