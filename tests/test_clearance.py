"""The robot scene's clearance-hole variant (spacerobot_mj.sim.clearance): compiles, steps 1 s with no
MuJoCo warning, has the hole width and chamfer it was asked for, rejects bad input, and jams the robot-held
box plug on the jamming rig's line."""

import mujoco
import numpy as np
import pytest

from spacerobot_mj.rigs import jamming_theory as th
from spacerobot_mj.sim import build_spec, load_model
from spacerobot_mj.sim.clearance import ClearanceHole

GEOMETRY_TOL_M = 1e-9  # ray distances to the walls: exact geometry, round-off only

HOLES = [ClearanceHole(), ClearanceHole(clearance=0.02, chamfer_m=0.002), ClearanceHole(plug="box", mu=0.3)]


@pytest.mark.parametrize("hole", HOLES, ids=["default", "chamfer", "box_plug"])
def test_clearance_scene_steps_without_warnings(hole):
    model, ix = load_model("clearance", hole=hole)
    assert ix.geom_pads.size == ix.sensor_pads.size == ix.act_clamp.size == ix.qpos_pad.size == 0
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    rng = np.random.default_rng(0)
    for k in range(round(1.0 / model.opt.timestep)):
        if k % 50 == 0:
            data.ctrl[ix.act_robot] = rng.uniform(-1.5, 1.5, 4)
        mujoco.mj_step(model, data)
    assert np.all(np.isfinite(data.qpos))
    assert all(w.number == 0 for w in data.warning), [(i, w.number) for i, w in enumerate(data.warning)]


@pytest.mark.parametrize("hole", HOLES, ids=["default", "chamfer", "box_plug"])
def test_clearance_hole_geometry(hole):
    """Rays from the hole axis hit the walls at D/2 below the chamfer and D/2 + ch/2 halfway up it."""
    model, ix = load_model("clearance", hole=hole)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    d = 2 * model.geom_size[ix.geom_plug, 0]
    D = d / (1 - hole.clearance)
    R = data.site_xmat[ix.site_mouth].reshape(3, 3)
    mouth = data.site_xpos[ix.site_mouth]
    geomid = np.zeros(1, dtype=np.int32)
    ch = hole.chamfer_m
    for depth, expect in ((0.05, D / 2), *(((ch / 2, D / 2 + ch / 2),) if ch else ())):
        for side in (-1.0, 1.0):
            p = mouth + R @ np.array([0.0, -depth, 0.0])
            dist = mujoco.mj_ray(model, data, p, R @ np.array([side, 0.0, 0.0]), None, 1, -1, geomid)
            assert abs(dist - expect) < GEOMETRY_TOL_M, (depth, side, dist, expect)
            assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(geomid[0])).startswith("hole_wall")
    g = model.geom("hole_wall_left")
    assert g.priority[0] == 1 and g.friction[0] == hole.mu


@pytest.mark.parametrize(
    "bad", [dict(clearance=0.0), dict(clearance=0.5), dict(mu=0.0), dict(chamfer_m=0.01), dict(plug="cone")]
)
def test_clearance_bad_input(bad):
    with pytest.raises(ValueError):
        build_spec("clearance", hole=ClearanceHole(**bad))


# --- the robot holds the box plug in two-point contact and pushes with J^T W (quasi-static) ---

ROBOT_JAM_M = 1e-5  # jammed at 1.05 Y*: < 0.01 mm of travel in 0.5 s (measured 2 um at lambda 2)
ROBOT_SLIDE_M = 1e-4  # slides at 0.95 Y*: > 0.1 mm in 0.5 s (measured 0.5 mm: the free-floating robot is heavy)


def _place_in_two_point_contact(model, ix, l: float, d: float, D: float) -> mujoco.MjData:
    """Arm joints (carrier at rest, theta0 = 0) that put the plug in two-point contact at depth l [m]:
    tip corner on the +x wall, the -x wall's mouth corner on the plug's side (docs/jamming.md, tilt A)."""
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    theta = th.tilt_at_depth(l, d, D)
    a, n = np.array([np.sin(theta), -np.cos(theta)]), np.array([np.cos(theta), np.sin(theta)])
    mujoco.mj_kinematics(model, data)
    tip = data.site_xpos[ix.site_mouth][:2] + np.array([-D / 2, 0.0]) + l * a + d / 2 * n
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    q, dof = ix.qpos_theta[1:], ix.dof_theta[1:]
    for _ in range(50):  # Newton on tip position and plug direction (plug +y along a: sum of angles = pi - theta)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        res = np.r_[data.site_xpos[ix.site_tip][:2] - tip, data.qpos[q].sum() - (np.pi - theta)]
        if np.max(np.abs(res)) < 1e-13:
            break
        mujoco.mj_jacSite(model, data, jp, jr, ix.site_tip)
        data.qpos[q] -= np.linalg.solve(np.vstack([jp[:2, dof], np.ones(3)]), res)
    mujoco.mj_forward(model, data)
    return data


def _robot_push(model, ix, data, X: float, Y: float, F_z: float = 1.0) -> float:
    """Arm torques J^T W for the tip wrench (X, Y) at F_z [N], ramped over 50 ms, held 0.5 s; returns the
    tip's travel into the hole after the ramp [m]."""
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, jr, ix.site_tip)
    dof = ix.dof_theta[1:]
    tau = jp[:2, dof].T @ np.array([X * F_z, -F_z]) + jr[2, dof] * Y * 0.01 * F_z
    ramp = round(0.05 / model.opt.timestep)
    for k in range(1, ramp + 1):
        data.qfrc_applied[dof] = tau * k / ramp
        mujoco.mj_step(model, data)
    y0 = data.site_xpos[ix.site_tip][1] - data.site_xpos[ix.site_mouth][1]
    mujoco.mj_step(model, data, round(0.5 / model.opt.timestep))
    mujoco.mj_forward(model, data)
    assert all(w.number == 0 for w in data.warning)
    return float(y0 - (data.site_xpos[ix.site_tip][1] - data.site_xpos[ix.site_mouth][1]))


def test_robot_plug_jams_above_the_line_and_slides_below():
    """The clearance variant at the scene's own options (RK4, dt 1 ms): the rig's line holds on the robot."""
    model, ix = load_model("clearance", hole=ClearanceHole(plug="box"))
    d = 2 * model.geom_size[ix.geom_plug, 0]
    D, mu, lam = d / 0.99, 0.5, 2.0
    l = lam * mu * d
    Y_star = th.exact_line(0.0, l, d, D, mu)
    assert _robot_push(model, ix, _place_in_two_point_contact(model, ix, l, d, D), 0.0, 1.05 * Y_star) < ROBOT_JAM_M
    assert _robot_push(model, ix, _place_in_two_point_contact(model, ix, l, d, D), 0.0, 0.95 * Y_star) > ROBOT_SLIDE_M


@pytest.mark.slow
def test_the_robot_inserts_into_the_clearance_hole_and_jams_when_the_grasp_is_off():
    """insertion_clearance (misalignment inside the 0.1 mm gap): the default controller completes it, momentum
    conserved; 0.15 mm off-centre: the plug lands on the chamfer, touches one wall, and the default's law with its
    compliance switched off, which holds x against the guiding contact force, jams (docs/jamming.md)."""
    import spacerobot_mj as sr

    r = sr.run(sr.load_scenario("insertion_clearance"))
    assert r.status == "ok" and r.metrics["success"], r.message
    assert r.metrics["linear_momentum_drift"] <= 1e-9
    assert set(r.metrics["contact_states"]) == {"free", "one-point", "two-point", "jammed"}
    stiff = {"compliance": {"enabled": False}}
    bad = sr.run(sr.load_scenario("insertion_clearance_misaligned"), options=stiff)
    assert bad.status == "force_limit" and not bad.metrics["success"], bad.message
    assert bad.metrics["contact_states"]["one-point"] > 0.0
    assert np.isin(bad.trajectory["contact_state"], [0, 1, 2, 3]).all()


#: The plug inside the hole at the end: the centre of its round nose (10 mm behind the tip on its axis) within the
#: radial gap of the hole's axis, plus the contact penetration [m] (depth alone also counts a plug beside the hole).
NOSE_R_M, INSIDE_TOL_M, HOLE_X_M = 0.010, 2e-5, 1.178
#: [compliant-insertion]'s bar on the clearance hole: peak contact force <= 3 F_yd, F_yd = 10 N [N].
PEAK_BAR_N = 30.0
#: The plug in line at the end: its tilt from the hole's axis within what the clearance lets a 40 mm engaged
#: cylinder lean, (D - d) / 40 mm = 5.1 mrad, plus 1 mrad [rad] (it starts 20 mrad off in the tilted scenario).
IN_LINE_RAD = 6e-3


def _inside(r) -> bool:
    X = r.trajectory["X"][-1]
    gap = 0.5 * (th.hole_width(0.02, 0.01) - 0.02)
    return abs(X[1] - NOSE_R_M * np.sin(X[3]) - HOLE_X_M) <= gap + INSIDE_TOL_M


@pytest.mark.slow
def test_the_default_guides_the_plug_in_off_its_grasp():
    """The default's compliance about the tip ([compliant-insertion]): 0.15 mm off-centre it completes the
    insertion inside the walls; 20 mrad tilted (insertion_clearance_tilted) the plug lands on the chamfer, meets
    the opposite wall (two-point contact, recorded in contact_sequence), turns into line and goes in."""
    import spacerobot_mj as sr

    for name in ("insertion_clearance_misaligned", "insertion_clearance_tilted"):
        r = sr.run(sr.load_scenario(name))
        m = r.metrics
        assert r.status == "ok" and m["success"], (name, r.message, m["criteria_failed"])
        assert m["placement"]["in_hole"] and _inside(r), f"{name}: the plug ended beside the hole"
        assert m["peak_contact_force_n"] <= PEAK_BAR_N, (name, m["peak_contact_force_n"])
        seq = [state for _, state in m["contact_sequence"]]
        assert "jammed" not in seq, name
        if name.endswith("tilted"):
            assert seq[0] == "free" and seq.index("one-point") < seq.index("two-point"), seq[:5]  # chamfer first
            assert abs(r.trajectory["X"][-1][3] - np.pi) <= IN_LINE_RAD


def test_contact_sequence_holds_each_state_over_its_window():
    """Chatter (a touch on and off within steps) is one contact, a short two-point touch shows, equal states merge."""
    from spacerobot_mj.core.metrics import contact_sequence

    t = np.arange(200) * 1e-3
    cs = np.zeros(200, dtype=int)
    cs[50:100:3] = 1  # one-point contact, chattering every third step
    cs[120:122] = 2  # a two-point touch of two steps
    cs[160:200] = 3
    seq = contact_sequence(t, cs, window_s=0.01)
    assert [s for _, s in seq] == ["free", "one-point", "free", "two-point", "free", "jammed"]
    assert seq[1][0] == pytest.approx(0.045) and seq[3][0] == pytest.approx(0.115)
