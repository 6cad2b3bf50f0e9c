"""The scenario key that selects the robot, and the three bundled spatial scenarios (docs/scenarios.md)."""

import pytest

from spacerobot_mj.core.scenario import ScenarioError, apply_overrides, load_scenario, parse_scenario
from spacerobot_mj.model.spatial_params import SPATIAL_TABLE1
from tests.helpers import imported

SPATIAL = ("spatial_insertion_constant_friction", "spatial_insertion_friction_jump", "spatial_extraction")
PLANAR_OF = {name: name.removeprefix("spatial_") for name in SPATIAL}


def test_the_planar_default_is_unchanged():
    sc = load_scenario("insertion_constant_friction")
    assert sc.model == "space_robot" and not sc.spatial


@pytest.mark.parametrize("name", SPATIAL)
def test_the_spatial_scenarios_are_the_planar_experiments_on_the_spatial_robot(name):
    sc, planar = load_scenario(name), load_scenario(PLANAR_OF[name])
    assert sc.spatial and sc.variant == planar.variant
    assert sc.stages == planar.stages and sc.friction == planar.friction and sc.success == planar.success
    assert sc.uncertainty == planar.uncertainty != {"carrier_mass_scale": 1.0, "payload_mass_scale": 1.0,
                                                     "link3_com_shift_m": 0.0}  # fmt: skip
    assert sc.controller == "spatial_nominal"


def test_the_spatial_belief_carries_the_three_errors():
    b = load_scenario("spatial_insertion_constant_friction").spatial_belief
    assert b.carrier.mass == pytest.approx(0.9 * SPATIAL_TABLE1.carrier.mass)
    assert b.carrier.inertia[1] == pytest.approx(0.9 * SPATIAL_TABLE1.carrier.inertia[1])
    assert b.plug.mass == pytest.approx(1.2 * SPATIAL_TABLE1.plug.mass)
    assert b.links[5].com[1] == pytest.approx(SPATIAL_TABLE1.links[5].com[1] + 0.02)
    assert b.links[:5] == SPATIAL_TABLE1.links[:5]


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ({"model": "spatial"}, "model: must be one of space_robot, spatial_robot"),
        ({"variant": "clearance"}, "variant: must be one of insertion, extraction"),
        ({"sensors": {"preset": "realistic"}}, "sensors: the spatial robot runs with ideal sensors"),
        ({"stages.insert.axis": [0.0, 0.0, 0.0, 1.0]}, "stages[2].axis: the spatial robot's task axis"),
    ],
)
def test_what_the_spatial_robot_does_not_take_is_refused_at_load(override, message):
    sc = load_scenario("spatial_insertion_constant_friction")
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_scenario(apply_overrides(sc.raw, override), sc.source)


@pytest.mark.slow
def test_parsing_a_spatial_scenario_loads_neither_mujoco_nor_pinocchio():
    code = "from spacerobot_mj.core.scenario import load_scenario\nload_scenario('spatial_extraction').spatial_belief"
    assert imported(code, ("mujoco", "pinocchio")) == []
