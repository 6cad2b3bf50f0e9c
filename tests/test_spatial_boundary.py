"""The spatial parameter set and the Pinocchio model are controller-side: they never import MuJoCo."""

import subprocess
import sys

import pytest


@pytest.mark.slow
@pytest.mark.parametrize("module", ["spacerobot_mj.model.spatial_params", "spacerobot_mj.model.spatial"])
def test_spatial_model_modules_do_not_import_mujoco(module):
    code = (
        f"import sys, {module}, spacerobot_mj.controllers; "
        "bad = [m for m in sys.modules if m == 'mujoco' or m.startswith('mujoco.')]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.slow
def test_the_generator_of_the_mjcf_needs_no_mujoco():
    """The MJCF writer is pure string building from the parameter set (it can run where MuJoCo is not installed)."""
    code = (
        "import sys, spacerobot_mj.sim.spatial_mjcf as g; g.robot_xml(); "
        "bad = [m for m in sys.modules if m == 'mujoco' or m.startswith('mujoco.')]; sys.exit(1 if bad else 0)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
