"""The spatial robot's MJCF: generated from the parameter set, carrying its numbers, compiling and stepping cleanly."""

import mujoco
import numpy as np
import pytest

from spacerobot_mj.model.spatial_params import ARM_JOINTS, SPATIAL_TABLE1
from spacerobot_mj.sim import mjcf
from spacerobot_mj.sim.mjcf import ModelNameError
from spacerobot_mj.sim.spatial_mjcf import ROBOT_XML, robot_xml
from spacerobot_mj.sim.spatial_model import load_spatial_model

EXACT = 1e-12  # numbers written with repr() and read back: equal to round-off
P = SPATIAL_TABLE1
#: Random-torque amplitudes [N m] of the stepping test: carrier attitude (3), shoulder yaw and pitch, elbow, wrist
#: (roll, pitch, twist): about 1 rad/s² on each axis, rates up to ~1.5 rad/s.
TORQUES = np.array([3.0, 3.0, 3.0, 1.5, 1.5, 1.5, 0.003, 0.05, 0.003])


def test_checked_in_mjcf_is_the_generators_output():
    """Edit spatial_params.py, then run `python -m spacerobot_mj.sim.spatial_mjcf`: the file must be current."""
    assert ROBOT_XML.read_text(encoding="utf-8") == robot_xml(P)


def _body(model, name):
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


def test_compiled_model_carries_the_parameter_set():
    """Masses, CoMs, principal inertias (frames unrotated), body positions, joint axes, sites and the pads, as the
    compiled MuJoCo model reads them, equal the parameter set (an independent check of the writer)."""
    model, ix = load_spatial_model()
    for link in (P.carrier, *P.links):
        b = _body(model, link.name)
        assert model.body_mass[b] == pytest.approx(link.mass, abs=EXACT)
        np.testing.assert_allclose(model.body_ipos[b], link.com, atol=EXACT)
        np.testing.assert_allclose(model.body_inertia[b], link.inertia, atol=EXACT)
        np.testing.assert_allclose(model.body_iquat[b], [1, 0, 0, 0], atol=EXACT)
        np.testing.assert_allclose(model.body_pos[b], link.pos, atol=EXACT)
        np.testing.assert_allclose(model.body_quat[b], [1, 0, 0, 0], atol=EXACT)
    for link, name in zip(P.links, ARM_JOINTS):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert model.jnt_bodyid[j] == _body(model, link.name)
        np.testing.assert_allclose(model.jnt_axis[j], link.axis, atol=EXACT)
        assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        a = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"tau{ARM_JOINTS.index(name) + 1}")
        np.testing.assert_allclose(model.actuator_ctrlrange[a], [-link.torque_limit, link.torque_limit])
    plug = _body(model, "plug")
    assert model.body_mass[plug] == P.plug.mass
    np.testing.assert_allclose(model.body_ipos[plug], P.plug.com, atol=EXACT)
    np.testing.assert_allclose(model.body_inertia[plug], P.plug.inertia, atol=EXACT)
    np.testing.assert_allclose(model.body_pos[_body(model, "gripper")], P.gripper, atol=EXACT)
    assert model.body_mass[_body(model, "gripper")] == 0.0
    np.testing.assert_allclose(model.site_pos[ix.site_tip], [0, P.tool_length, 0], atol=EXACT)
    np.testing.assert_allclose(model.site_pos[ix.site_o1], P.o1, atol=EXACT)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.site_xpos[ix.site_mouth], P.hole.mouth, atol=EXACT)
    for f in P.fixture:
        b = _body(model, f.name)
        np.testing.assert_allclose(data.xpos[b], f.pos, atol=EXACT)
        assert model.body_mass[b] == f.mass
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f.name)
        np.testing.assert_allclose(model.jnt_axis[j], f.axis, atol=EXACT)
    assert model.body_subtreemass[ix.body_carrier] == pytest.approx(P.total_mass, abs=EXACT)
    # the free joint's attitude motors act about the carrier's body axes
    for k, a in enumerate(ix.act_attitude):
        np.testing.assert_allclose(model.actuator_gear[a], np.eye(6)[3 + k])


def test_scene_options():
    """Zero gravity; RK4 at 1 ms; elliptic cones, impratio 100, tolerance 1e-13 (scene.xml's comment); noslip iterations
    for the static holds; the offscreen buffer covers a 640x480 video; the cameras the views use exist."""
    model, _ = load_spatial_model()
    o = model.opt
    assert o.gravity.tolist() == [0.0, 0.0, 0.0] and o.disableflags & mujoco.mjtDisableBit.mjDSBL_GRAVITY
    assert o.integrator == mujoco.mjtIntegrator.mjINT_RK4 and o.timestep == 0.001
    assert o.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and o.impratio == 100 and o.tolerance == 1e-13
    assert o.noslip_iterations > 0
    assert model.vis.global_.offwidth >= 640 and model.vis.global_.offheight >= 480
    cams = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)}
    assert {"tracking", "hole_closeup"} <= cams
    assert model.jnt_limited.sum() == 0  # limit constraints break momentum conservation under RK4 (docs/model.md)


@pytest.mark.parametrize("variant", ["insertion", "extraction"])
@pytest.mark.parametrize("rigid_pads", [False, True])
def test_scene_steps_without_warnings(variant, rigid_pads):
    model, ix = load_spatial_model(variant, rigid_pads=rigid_pads)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(0)
    for k in range(1000):
        if k % 50 == 0:
            data.ctrl[ix.act_robot] = TORQUES * rng.uniform(-1, 1, 9)
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert all(w.number == 0 for w in data.warning), [(i, w.number) for i, w in enumerate(data.warning)]


def test_index_resolves_and_a_missing_name_lists_what_exists():
    _, ix = load_spatial_model("extraction")
    assert ix.qpos_free.size == 7 and ix.dof_free.size == 6 and ix.qpos_release.size == 7 and ix.eq_grasp >= 0
    assert ix.act_robot.tolist() == list(range(9)) and ix.act_clamp.size == 4 and ix.sensor_pads.size == 4
    model, _ = load_spatial_model("insertion")
    with pytest.raises(ModelNameError, match="tau0_x"):  # the message lists the actuators there are
        mjcf._id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "tau7", "actuator", model.nu)
