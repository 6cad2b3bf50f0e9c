"""The spatial plant, its run loop and its metrics (docs/metrics.md, "The spatial robot")."""

import math

import numpy as np
import pinocchio as pin
import pytest

from spacerobot_mj.controllers.spatial_interface import SpatialObservation, lift_rows
from spacerobot_mj.core.scenario import load_scenario, parse_scenario
from spacerobot_mj.core.spatial_run import planar_pose, run_spatial
from spacerobot_mj.sim.spatial_plant import SpatialPlant
from spacerobot_mj.sim.spatial_recorder import rotation_log
from tests import helpers

ROUND_OFF = 1e-12  # [m, rad] geometry that must agree to round-off
PLANAR_START = (1.7, 0.5196152422706632)  # B_t at t = 0 of the planar 5.1 (its scenario file's comment) [m]


def short(name: str, seconds: float = 0.2):
    """The scenario cut to its first ``seconds`` [s] (one stage)."""
    return helpers.short(name, seconds)


def test_the_lift_of_a_planar_row_and_back():
    rng = np.random.default_rng(0)
    X = rng.uniform(-3, 3, (20, 4))
    L = lift_rows(X, X, X)
    back = np.array([planar_pose(R0, p, R) for R0, p, R in zip(L["R0_d"], L["p_d"], L["R_d"])])
    assert np.abs(np.angle(np.exp(1j * (back - X)))).max() < ROUND_OFF
    # the plug axis (+y of the tracked frame) points along (sin theta_t, cos theta_t, 0), as eq. 4 reads it
    assert np.allclose(L["R_d"][:, :, 1], np.column_stack([np.sin(X[:, 3]), np.cos(X[:, 3]), np.zeros(20)]))
    assert np.allclose(L["w_d"][:, 2], -X[:, 3]) and np.allclose(L["v_d"][:, :2], X[:, 1:3])


def test_rotation_log_is_pinocchios():
    rng = np.random.default_rng(1)
    for _ in range(50):
        w = rng.normal(size=3) * rng.choice([1e-9, 1e-3, 1.0, 3.0])
        R = pin.exp3(w)
        assert np.abs(rotation_log(R[None])[0] - pin.log3(R)).max() < 1e-9


def test_the_plant_starts_in_the_planar_pose():
    p = SpatialPlant(load_scenario("spatial_insertion_constant_friction"))
    R0, tip, R = p.truth_pose("plug_tip")
    assert np.abs(tip - [*PLANAR_START, 0.0]).max() < ROUND_OFF and np.abs(R0 - np.eye(3)).max() == 0.0
    assert abs(planar_pose(R0, tip, R)[3] - (math.pi / 6 + 2 * math.pi / 3)) < ROUND_OFF  # theta1 + theta2 + theta3
    e = SpatialPlant(load_scenario("spatial_extraction"))
    assert abs(e.fixture.depth(e.data) - 0.05) < 1e-6  # the plug waits in the hole, tip 0.05 m deep (5.3)


def test_torques_reach_mujoco_only_through_the_actuators_clipped():
    p = SpatialPlant(load_scenario("spatial_insertion_constant_friction"))
    cmd = np.array([500.0, -500.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    tau = p.actuate(cmd)
    assert np.array_equal(tau, np.clip(cmd, p.ctrl_lo, p.ctrl_hi)) and tau[0] < 500.0
    assert np.array_equal(p.data.ctrl[p.ix.act_robot], tau)
    assert not p.data.qfrc_applied.any() and not p.data.xfrc_applied.any()


def test_the_observation_is_what_a_robot_senses():
    obs = SpatialPlant(load_scenario("spatial_insertion_constant_friction")).observe()
    assert set(vars(obs)) == {"t", "carrier_quat", "carrier_rate", "q_arm", "qd_arm", "wrist_force", "wrist_torque"}
    assert isinstance(obs, SpatialObservation) and obs.q_arm.shape == (6,) and obs.wrist_force.shape == (3,)


class Still:
    """Zero torques: the robot floats at rest."""

    def compute(self, obs, ref):
        return np.zeros(9)


def test_a_short_run_records_every_step_and_scores_it():
    r = run_spatial(short("spatial_insertion_constant_friction"), Still())
    m, A = r.metrics, r.arrays
    n = round(0.2 / 0.001) + 1
    assert r.status == "ok" and len(A["t"]) == n and A["qpos"].shape[0] == n and A["tau"].shape == (n, 9)
    assert m["linear_momentum_drift"] < 1e-12  # at rest, nothing moves
    # the robot stays where it started while the quintic moves off: the spec compares them
    assert m["spec"]["max_abs"]["position_m"][0] == pytest.approx(np.abs(A["p"][:, 0] - A["p_d"][:, 0]).max())
    assert set(m["spec"]["tolerance"]) == {"position_m", "orientation_rad", "attitude_rad"}


class Eight:
    def compute(self, obs, ref):
        return np.zeros(8)


def test_a_controller_that_returns_eight_torques_ends_the_run():
    r = run_spatial(short("spatial_insertion_constant_friction", 0.01), Eight())
    assert r.status == "controller_error" and "expected 9 torques" in r.message and not r.metrics["success"]


def test_an_insertion_that_stays_out_misses_its_target():
    sc = load_scenario("spatial_insertion_constant_friction")
    pi = math.pi
    insert = {"name": "insert", "t_start": 0.0, "t_end": 0.05, "impedance": "measured", "F_yd": 10.0, "contact": True,
              "X_d": {"points": [[0.0, 0.0, 1.178, 0.0, pi], [0.05, 0.0, 1.178, -0.05, pi]]}}  # fmt: skip
    r = run_spatial(parse_scenario({**sc.raw, "duration_s": 0.05, "stages": [insert]}, sc.source), Still())
    m = r.metrics
    assert "target" in m["criteria_failed"] and "the tip at 0.049 m deep" in m["success_criterion"]


def test_the_mcap_shows_the_spatial_robot_in_3d(tmp_path):
    import mujoco
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    from spacerobot_mj.core.spatial_run import save_spatial
    from spacerobot_mj.sim.spatial_model import load_spatial_model

    r = run_spatial(short("spatial_insertion_constant_friction", 0.1))
    save_spatial(r, tmp_path, mcap=True)
    with open(tmp_path / "run.mcap", "rb") as f:
        msgs = [(ch.topic, msg) for _, ch, _, msg in make_reader(f, decoder_factories=[DecoderFactory()])
                .iter_decoded_messages()]  # fmt: skip
    tfs = [m for topic, m in msgs if topic == "/tf"]
    scene = next(m for topic, m in msgs if topic == "/scene")
    assert len(tfs) == 11  # every 10 ms of 0.1 s, both ends
    frames = {t.child_frame_id: t for t in tfs[-1].transforms}
    assert {"carrier", "upper_arm", "forearm", "hand", "plug", "pad_left"} <= set(frames)
    assert {e.frame_id for e in scene.entities} <= set(frames)
    model, _ = load_spatial_model("insertion")
    data = mujoco.MjData(model)
    data.qpos[:] = r.arrays["qpos"][-1]
    mujoco.mj_kinematics(model, data)
    hand = frames["hand"]  # its pose in its parent body's frame (the MJCF's body tree, output/scene.py)
    b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "hand")
    parent = int(model.body_parentid[b])
    assert hand.parent_frame_id == mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, parent)
    R_parent = data.xmat[parent].reshape(3, 3)
    want = R_parent.T @ (data.xpos[b] - data.xpos[parent])
    got = np.array([hand.translation.x, hand.translation.y, hand.translation.z])
    assert np.abs(got - want).max() < ROUND_OFF
    wrist = frames["wrist_yoke"]  # the wrist pitch turns it: the recorded motion reaches /tf
    first = next(t for t in tfs[0].transforms if t.child_frame_id == "wrist_yoke")
    assert abs(wrist.rotation.z - first.rotation.z) > 1e-9
