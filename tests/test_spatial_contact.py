"""The free-floating spatial robot in contact: linear momentum, the grasp, the wrist force/torque sensor.

The rig (tests/spatial_push.py) pushes the plug through the pads with the arm (5.1's 9.5 N friction) and, in the
extraction variant, closes the grasp on the free plug and pulls it out through the 18.5 N static hold and the
9.5 + 100 s N sliding friction (5.3's profile).
"""

import mujoco
import numpy as np
import pytest

from spacerobot_mj.sim.spatial_friction import SpatialFrictionFixture
from spacerobot_mj.sim.spatial_model import (
    close_grasp,
    load_spatial_model,
    momentum,
    place_plug_at_gripper,
    place_plug_in_hole,
)

from . import spatial_push

MOMENTUM_MAX = 1e-9  # [kg m/s] the bar for the total linear momentum in contact
#: [kg m/s] no contact, 10 s of random torques. The rigid tree: RK4 keeps 5.7e-11. The weld is a soft loop closure
#: (5 ms) that RK4 integrates with an error that comes and goes (1.5e-9 at 0.47 s, 3.5e-10 at 10 s).
MOMENTUM_FREE_MAX = {"insertion": 1e-9, "extraction": 2e-9}
GRASP_SLIP_MAX_M = 1e-4  # [m] the weld's compliance under ~20 N (solref 5 ms, solimp 0.99-0.999): 0.017 mm measured
WRIST_TOL_N = 1e-6  # [N] sensor vs m a - F_contact: 4e-14 N (rigid plug), 5e-9 N (through the hard weld)
#: Random-torque amplitudes [N m]: carrier attitude (3), shoulder yaw and pitch, elbow, wrist roll, pitch, twist;
#: about 1 rad/s² on each axis (the wrist's roll and twist inertias are ~1e-3 kg m²): rates up to ~1.5 rad/s.
TORQUES = np.array([3.0, 3.0, 3.0, 1.5, 1.5, 1.5, 0.003, 0.05, 0.003])


@pytest.fixture(scope="module")
def pushed():
    return spatial_push.insertion()


@pytest.fixture(scope="module")
def pulled():
    return spatial_push.extraction()


@pytest.mark.slow
def test_momentum_conserved_while_the_plug_slides_in(pushed):
    assert pushed.depth[-1] - pushed.depth[0] > 0.015  # it slid ~19 mm through the pads
    assert pushed.drift() <= MOMENTUM_MAX, pushed.drift()


@pytest.mark.slow
def test_grasp_breakaway_and_extraction_conserve_momentum(pulled):
    """The weld closes on the free plug, the pull breaks the 18.5 N static hold, the plug slides out of the pads."""
    names = [e for _, e in pulled.events]
    assert names.count("breakaway") == 1 and "plug out" in names
    assert pulled.depth[-1] < 0.0
    assert pulled.grasp_slip_m <= GRASP_SLIP_MAX_M
    assert pulled.drift() <= MOMENTUM_MAX, pulled.drift()


@pytest.mark.slow
@pytest.mark.parametrize("case", ["pushed", "pulled"])
def test_wrist_sensor_reads_the_force_on_the_plug(case, request):
    """The force/torque sensor on the (massless) gripper reads the force the hand exerts on the plug, m a - F_contact,
    through the rigid attachment (insertion) and through the weld (extraction, after the grasp)."""
    r = request.getfixturevalue(case)
    t = np.array(r.t)
    sel = t > 0.15  # insertion: any time; extraction: after the grasp (0.1 s)
    expected = np.array(r.plug_acc)[sel] - np.array(r.contact)[sel]
    wrist = np.array(r.wrist)[sel]
    assert np.abs(expected).max() > 5.0  # it is loaded (the friction, the pull)
    assert np.abs(wrist - expected).max() <= WRIST_TOL_N


@pytest.mark.slow
def test_momentum_while_the_arm_moves_and_the_plug_waits_in_the_hole():
    """5.3 before the grasp: the plug clamped in the hole by the 18.5 N static hold, the arm and the carrier moving
    under 5 s of random torques. The plug's coordinates are the carrier's: it stays put (as the gripper's child,
    tried first, the same run lost 3.9e-7 kg m/s and the plug slid 7 mm)."""
    model, ix = load_spatial_model("extraction")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    place_plug_in_hole(model, data, ix, 0.05)
    fixture = SpatialFrictionFixture(model, ix, spatial_push.EXTRACTION)
    fixture.reset(data)
    rng = np.random.default_rng(0)
    p0 = momentum(model, data, ix).copy()
    worst = 0.0
    for k in range(5000):
        if k % 50 == 0:
            data.ctrl[ix.act_robot] = TORQUES * rng.uniform(-1, 1, 9)
        fixture.update(data, data.time)
        mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)
        worst = max(worst, float(np.abs(momentum(model, data, ix) - p0).max()))
    assert abs(fixture.depth(data) - 0.05) < 1e-5  # held by the static friction
    assert worst <= MOMENTUM_MAX, worst


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["insertion", "extraction"])
def test_momentum_conserved_under_random_torques_without_contact(variant):
    """10 s of random torques (rates up to ~1.5 rad/s) from the initial pose, no contact: the plug rigid in the
    gripper (insertion), or grasped by the weld (extraction: free joint, arm, release joints and the weld)."""
    model, ix = load_spatial_model(variant)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    if variant == "extraction":
        place_plug_at_gripper(model, data, ix)
        close_grasp(model, data, ix)
    rng = np.random.default_rng(0)
    p0 = momentum(model, data, ix).copy()
    worst = 0.0
    for k in range(10_000):
        if k % 50 == 0:
            data.ctrl[ix.act_robot] = TORQUES * rng.uniform(-1, 1, 9)
        mujoco.mj_step(model, data)
        mujoco.mj_forward(model, data)
        worst = max(worst, float(np.abs(momentum(model, data, ix) - p0).max()))
    assert data.ncon == 0
    assert worst <= MOMENTUM_FREE_MAX[variant], worst
