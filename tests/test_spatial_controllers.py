"""The spatial robot's controllers on the Pinocchio model (no MuJoCo) and what they reach on 5.1-5.3."""

import numpy as np
import pytest

from spacerobot_mj.controllers.loading import ControllerError
from spacerobot_mj.controllers.spatial import SpatialImpedance
from spacerobot_mj.controllers.spatial_interface import SpatialObservation, SpatialReference
from spacerobot_mj.controllers.spatial_loading import load_spatial_controller
from spacerobot_mj.core.scenario import load_scenario
from spacerobot_mj.model.spatial import SpatialModel
from spacerobot_mj.model.spatial_params import SPATIAL_TABLE1
from tests.helpers import imported

ROUND_OFF = 1e-10  # two evaluations of the same quantities, relative to their scale
SPATIAL = ("spatial_insertion_constant_friction", "spatial_insertion_friction_jump", "spatial_extraction")


@pytest.mark.parametrize("frame", ["plug_tip", "gripper"])
def test_the_lean_update_is_the_full_one(frame):
    """update_task (P = 0 through the CoM, no solves) against full_state + update (the momentum solve)."""
    rng = np.random.default_rng(3)
    a, b = SpatialModel(SPATIAL_TABLE1, True, frame), SpatialModel(SPATIAL_TABLE1, True, frame)
    for _ in range(10):
        quat = rng.normal(size=4)
        quat /= np.linalg.norm(quat)
        w, qa, qd = rng.normal(size=3), rng.normal(size=6), rng.normal(size=6)
        a.update(*a.full_state(quat, w, qa, qd))
        b.update_task(quat, w, qa, qd)
        for x, y in ((a.M_theta, b.M_theta), (a.c_theta, b.c_theta), (a.J_rel, b.J_rel), (a.dJ_rel_qd, b.dJ_rel_qd),
                     (a.tip_in_carrier.homogeneous, b.tip_in_carrier.homogeneous), (a.v, b.v)):  # fmt: skip
            assert np.abs(x - y).max() <= ROUND_OFF * max(1.0, np.abs(x).max())


def test_computed_torque_gives_the_commanded_task_acceleration():
    """On the exact model at rest, tau makes (d omega0/dt, J_rel theta_ddot + dJ_rel theta_dot) = -K_P e."""
    ctrl = SpatialImpedance(wrist_feedforward=False)
    ctrl.reset(SPATIAL_TABLE1, 0.001)
    quat, q_arm = np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.1, 0.5, 1.0, 0.2, 1.0, -0.3])
    m = SpatialModel(SPATIAL_TABLE1, True, "plug_tip").update_task(quat, np.zeros(3), q_arm, np.zeros(6))
    p = m.tip_in_carrier.translation - np.array(SPATIAL_TABLE1.o1)
    delta = np.array([1e-3, -2e-3, 5e-4])
    ref = SpatialReference(p_d=p - delta, R_d=m.tip_in_carrier.rotation.copy())
    obs = SpatialObservation(0.0, quat, np.zeros(3), q_arm, np.zeros(6), np.zeros(3), np.zeros(3))
    tau = ctrl.compute(obs, ref)
    v_dot = m.reduced_acceleration(tau)
    a_task = np.concatenate([v_dot[:3], m.J_rel @ v_dot[3:] + m.dJ_rel_qd])
    assert np.abs(a_task - np.concatenate([np.zeros(3), -(25.0**2) * delta, np.zeros(3)])).max() < 1e-9


def test_spatial_controllers_are_named_and_checked():
    assert isinstance(load_spatial_controller("spatial_nominal").controller, SpatialImpedance)
    assert load_spatial_controller("spatial_pd").controller.law == "pd"
    with pytest.raises(ControllerError, match="unknown spatial controller 'nominal_rbf'"):
        load_spatial_controller("nominal_rbf")
    with pytest.raises(ControllerError, match="omgea"):
        load_spatial_controller("spatial_nominal", {"omgea": 3.0})


@pytest.mark.slow
def test_the_spatial_controllers_do_not_import_mujoco():
    assert imported("import spacerobot_mj.controllers.spatial, spacerobot_mj.controllers.spatial_loading") == []


@pytest.mark.slow
@pytest.mark.parametrize("name", SPATIAL)
def test_the_default_meets_the_spec_on_the_spatial_scenarios_with_the_uncertain_model(name):
    from spacerobot_mj.core.spatial_run import run_spatial

    sc = load_scenario(name)
    assert sc.uncertainty["payload_mass_scale"] != 1.0
    m = run_spatial(sc).metrics
    assert m["status"] == "ok" and m["success"], m["criteria_failed"]
    assert m["spec"]["met"], m["spec"]["max_abs"]
    assert m["linear_momentum_drift_in_contact"] <= 1e-9
    assert m["spec"]["controller_s_agrees"]  # the testbed's X_c is the controller's


def test_the_network_learns_against_the_error():
    """Liu & Chen 2023, eq. 14-16: f_hat = 0 from zero weights; the update grows it with the sign of X_delta = X_c - X
    on the channel that has the error, so the residual acceleration closes it."""
    ctrl = load_spatial_controller("spatial_nominal_rbf").controller
    ctrl.reset(SPATIAL_TABLE1, 0.001)
    quat, q_arm = np.array([1.0, 0.0, 0.0, 0.0]), np.array([0.1, 0.5, 1.0, 0.2, 1.0, -0.3])
    m = SpatialModel(SPATIAL_TABLE1, True, "plug_tip").update_task(quat, np.zeros(3), q_arm, np.zeros(6))
    p = m.tip_in_carrier.translation - np.array(SPATIAL_TABLE1.o1)
    ref = SpatialReference(p_d=p - np.array([0.0, 2e-3, 0.0]), R_d=m.tip_in_carrier.rotation.copy())
    obs = SpatialObservation(0.0, quat, np.zeros(3), q_arm, np.zeros(6), np.zeros(3), np.zeros(3))
    ctrl.compute(obs, ref)
    assert not ctrl.state()["f_hat"].any()
    ctrl.compute(obs, ref)
    f = ctrl.state()["f_hat"]
    assert f[4] < 0 and abs(f[4]) > 10 * max(abs(f[3]), abs(f[5]))  # y: X ahead of X_c by 2 mm


KERNEL_ROUND_OFF = 1e-12  # the compiled law against its numpy path: the same operations, other summation orders


def _random_rotation(rng) -> np.ndarray:
    import pinocchio as pin

    return pin.exp3(rng.normal(size=3) * rng.choice([1e-7, 0.3, 2.0]))


def test_the_compiled_law_is_its_numpy_path():
    """SpatialImpedance(compiled=True) against compiled=False on one random sequence of observations and references
    (every impedance mode, held plug or not, both tracked frames, mode switches restarting the admittance)."""
    from spacerobot_mj.controllers.spatial_kernel import log3, solve_kernel

    rng = np.random.default_rng(7)
    fast, ref_ctrl = SpatialImpedance(compiled=True), SpatialImpedance(compiled=False)
    assert fast.compiled and not ref_ctrl.compiled and not SpatialImpedance(law="pd").compiled
    for c in (fast, ref_ctrl):
        c.reset(SPATIAL_TABLE1, 0.001)
    modes = ["off", "measured", "measured", "virtual", "measured", "off"]
    for k in range(60):
        quat = rng.normal(size=4)
        obs = SpatialObservation(t=k * 1e-3, carrier_quat=quat / np.linalg.norm(quat), carrier_rate=rng.normal(size=3),
                                 q_arm=rng.uniform(-1.5, 1.5, 6), qd_arm=rng.normal(size=6),
                                 wrist_force=rng.normal(size=3) * 10, wrist_torque=rng.normal(size=3))  # fmt: skip
        n = rng.normal(size=3)
        ref = SpatialReference(R0_d=_random_rotation(rng), omega0_d=rng.normal(size=3), alpha0_d=rng.normal(size=3),
                               p_d=rng.normal(size=3), v_d=rng.normal(size=3), a_d=rng.normal(size=3),
                               R_d=_random_rotation(rng), w_d=rng.normal(size=3), dw_d=rng.normal(size=3),
                               F_yd=float(rng.normal() * 10), axis=n / np.linalg.norm(n), impedance=modes[k // 10],
                               holding=bool(k % 3), tracked=("plug_tip", "gripper")[k % 2])  # fmt: skip
        a, b = fast.compute(obs, ref), ref_ctrl.compute(obs, ref)
        assert np.abs(a - b).max() <= KERNEL_ROUND_OFF * np.abs(b).max(), k
        sa, sb = fast.state(), ref_ctrl.state()
        assert abs(sa["s"] - sb["s"]) <= KERNEL_ROUND_OFF * max(abs(sb["s"]), 1e-9), k
        assert abs(sa["F_meas"] - sb["F_meas"]) <= KERNEL_ROUND_OFF * max(abs(sb["F_meas"]), 1.0)
        assert np.abs(sa["e"] - sb["e"]).max() <= KERNEL_ROUND_OFF * max(np.abs(sb["e"]).max(), 1.0)
    A, y, x = rng.normal(size=(6, 6)), rng.normal(size=6), np.empty(6)
    solve_kernel(A, y, x)
    assert np.abs(x - np.linalg.solve(A, y)).max() <= KERNEL_ROUND_OFF * np.abs(x).max()
    out = np.empty(3)
    for _ in range(20):
        R = _random_rotation(rng)
        log3(R, out)
        assert np.abs(out - pin_log3(R)).max() <= KERNEL_ROUND_OFF


def pin_log3(R: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    return pin.log3(R)


def test_the_compiled_reduction_is_its_numpy_reference():
    from spacerobot_mj.model.spatial import reduce_kernel, reduce_reference

    rng = np.random.default_rng(11)
    for _ in range(10):
        A = rng.normal(size=(12, 12))
        Mu = np.triu(A @ A.T + 12 * np.eye(12)) + np.tril(rng.normal(size=(12, 12)), -1)  # garbage below: unread
        Mu[:3, :3] = np.triu(np.eye(3) * 28.6)
        c = rng.normal(size=12)
        M, Mt, ct = np.empty((12, 12)), np.empty((9, 9)), np.empty(9)
        reduce_kernel(Mu, c, M, Mt, ct)
        for x, y in zip((M, Mt, ct), reduce_reference(Mu, c)):
            assert np.abs(x - y).max() <= KERNEL_ROUND_OFF * np.abs(y).max()


def test_the_compiled_sensed_state_is_its_numpy_reference():
    """MuJoCo's (w, x, y, z) sensed quaternion, unnormalised, into Pinocchio's (x, y, z, w) q with the base at the
    origin, and v = (0, body rate, arm rates): the kernel against its numpy reference, and against Pinocchio's
    own normalisation of the quaternion."""
    import pinocchio as pin

    from spacerobot_mj.model.spatial import NQ, NV, _sensed_state, sensed_state_reference

    rng = np.random.default_rng(12)
    for _ in range(10):
        quat, w, qa, qda = 1.7 * rng.normal(size=4), rng.normal(size=3), rng.normal(size=6), rng.normal(size=6)
        x, v = np.full(NQ, np.nan), np.full(NV, np.nan)
        _sensed_state(quat, w, qa, qda, x, v)
        q_ref, v_ref = sensed_state_reference(quat, w, qa, qda)
        assert np.abs(x - q_ref).max() <= KERNEL_ROUND_OFF and np.array_equal(v, v_ref)
        unit = pin.Quaternion(quat[0], *quat[1:]).normalized()
        assert np.abs(x[3:7] - unit.coeffs()).max() <= KERNEL_ROUND_OFF  # coeffs(): (x, y, z, w)


@pytest.mark.slow
def test_the_compiled_law_runs_its_numpy_paths_trajectory():
    """The whole spatial 5.1 (free space, the mode switches, the insertion in contact with friction) with the
    compiled law and with its numpy path: the same trajectory to round-off, the same events and verdicts."""
    from spacerobot_mj.core.spatial_run import run_spatial

    sc = load_scenario("spatial_insertion_constant_friction")
    fast, ref = (run_spatial(sc, SpatialImpedance(compiled=c)) for c in (True, False))
    assert fast.status == ref.status == "ok" and fast.events == ref.events
    assert fast.metrics["success"] and ref.metrics["success"]
    a, b = fast.arrays, ref.arrays
    assert a["qpos"].shape == b["qpos"].shape
    assert np.abs(a["qpos"] - b["qpos"]).max() <= 1e-12  # [m, rad]; measured 1.7e-15
    assert np.abs(a["tau"] - b["tau"]).max() <= 1e-9 * np.abs(b["tau"]).max()  # measured 6e-13 relative
    assert np.abs(a["s"] - b["s"]).max() <= 1e-12  # [m]; measured 2.5e-17
