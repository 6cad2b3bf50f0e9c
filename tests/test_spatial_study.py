"""Studies of the spatial robot: its controllers named in a study, its runs as rows (docs/studies.md)."""

import pytest

from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.core.tomlw import dumps
from spacerobot_mj.study.spec import load_study
from spacerobot_mj.study.task import rerun_to_dir, run_one
from tests.helpers import short_raw


def test_the_bundled_spatial_study_names_the_spatial_default():
    st = load_study("studies/spatial_friction_5_1.toml")
    assert st.controllers == ("spatial_nominal",) and "friction.kinetic_n" in [d.key for d in st.dispersions]


@pytest.mark.slow
def test_a_spatial_run_is_a_row_of_its_metrics():
    raw = short_raw("spatial_insertion_constant_friction", 0.05)
    row = run_one(dumps(raw), "spatial.toml", {"uncertainty.payload_mass_scale": 1.5}, "spatial_nominal", 3)
    assert row["status"] == "ok", row["message"]
    assert row["trajectory.steps"] == 51 and row["success"] in (True, False)
    assert {"spec.max_abs.position_m.2", "linear_momentum_drift_in_contact", "trajectory.final_p.z_m"} <= set(row)
    bad = run_one(dumps(raw), "spatial.toml", {}, "nominal_rbf", 0)
    assert bad["status"] == "error" and "unknown spatial controller" in bad["message"]


@pytest.mark.slow
def test_a_spatial_rerun_writes_what_run_writes(tmp_path):
    raw = dict(load_scenario("spatial_insertion_constant_friction").raw)
    raw["duration_s"] = 0.05
    raw["stages"] = [{**raw["stages"][0], "t_end": 0.05, "settle_s": 0.0}]
    out = tmp_path / "rerun"
    row = rerun_to_dir(dumps(raw), "spatial.toml", {}, "spatial_nominal", 3, out, mcap=True, video=False)
    assert row["status"] == "ok", row["message"]
    names = {p.name for p in out.iterdir()} | {p.name for p in (out / "plots").iterdir()}
    assert {"metrics.json", "trajectory.npz", "run.mcap", "errors.png", "force.png", "torques.png"} <= names
    assert "video.mp4" not in names
    rerun_to_dir(dumps(raw), "spatial.toml", {}, "spatial_nominal", 3, tmp_path / "bare", mcap=False, video=False)
    assert not (tmp_path / "bare" / "run.mcap").exists()


@pytest.mark.parametrize("bad", ["spatial_nominl"])
def test_a_misspelt_controller_is_refused_at_load(bad, tmp_path):
    from spacerobot_mj.study.spec import StudyError

    p = tmp_path / "s.toml"
    p.write_text(open("studies/spatial_friction_5_1.toml").read().replace('"spatial_nominal"', f'"{bad}"'))
    with pytest.raises(StudyError, match=bad):
        load_study(p)
