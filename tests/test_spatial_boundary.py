"""The spatial parameter set and the Pinocchio model are controller-side: they never import MuJoCo."""

import pytest

from tests.helpers import imported


@pytest.mark.slow
@pytest.mark.parametrize("module", ["spacerobot_mj.model.spatial_params", "spacerobot_mj.model.spatial"])
def test_spatial_model_modules_do_not_import_mujoco(module):
    assert imported(f"import {module}, spacerobot_mj.controllers") == []


@pytest.mark.slow
def test_the_generator_of_the_mjcf_needs_no_mujoco():
    """The MJCF writer is pure string building from the parameter set (it can run where MuJoCo is not installed)."""
    assert imported("import spacerobot_mj.sim.spatial_mjcf as g\ng.robot_xml()") == []
