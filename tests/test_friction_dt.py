"""`spacerobot-mj friction` measures at the scenario's physics dt and at the --dt list."""

import dataclasses
import json

import pytest

from spacerobot_mj.cli import main
from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.rigs.calibrate import calibrate_scenario


@pytest.mark.slow
def test_friction_measures_at_the_scenario_dt_and_the_dt_list(tmp_path):
    assert main(["friction", "insertion_friction_jump", "--dt", "0.0005", "--out", str(tmp_path / "a")]) == 0
    r = json.loads((tmp_path / "a" / "friction.json").read_text())
    assert set(r["per_dt"]) == {"0.0005", "0.001"}
    assert r["dt_s"] == load_scenario("insertion_friction_jump").physics_dt_s == 0.001
    assert r["segments"] == r["per_dt"]["0.001"]["segments"]


@pytest.mark.slow
def test_a_scenario_at_another_dt_is_measured_at_that_dt(tmp_path):
    sc = dataclasses.replace(load_scenario("extraction"), physics_dt_s=0.0005)
    r = calibrate_scenario(sc, tmp_path)
    assert set(r["per_dt"]) == {"0.0005"} and r["dt_s"] == 0.0005


def test_a_bad_dt_is_refused(tmp_path):
    with pytest.raises(ValueError, match="physics dt"):
        calibrate_scenario(load_scenario("extraction"), tmp_path, [0.0])
