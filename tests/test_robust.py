"""The default controller with realistic sensors, and its sensor pre-stage (controllers/estimation.py).

Synthetic signals against closed forms (the rate observer on a ramp, the lateral low-pass on a step, the delay
prediction), the pass-through with ideal readings, the engagement of the inner controller's option, and the
bundled 5.1 with ``[sensors] preset = "realistic"``.
"""

import math
import tomllib

import numpy as np
import pytest

import spacerobot_mj as sr
from spacerobot_mj.controllers import ENGAGED_WRIST_LOWPASS_HZ, EstimatedController, SensorEstimator, load_controller
from spacerobot_mj.controllers.estimation import EVIDENCE_STEPS
from spacerobot_mj.controllers.interface import Observation
from spacerobot_mj.core.scenario import parse_scenario, resolve_path
from spacerobot_mj.model.params import TABLE1

DT = 1e-3


def _obs(t, q, qd, f=(0.0, 0.0), m=0.0):
    return Observation(t=t, q_theta=np.asarray(q, float), q_theta_dot=np.asarray(qd, float),
                       wrist_force=np.asarray(f, float), wrist_torque=m)  # fmt: skip


def _differenced(q_rows):
    """Sensed rates as a differencing encoder gives them: (q_k - q_{k-1}) / dt, the first one 0."""
    qd = np.zeros_like(q_rows)
    qd[1:] = (q_rows[1:] - q_rows[:-1]) / DT
    return qd


def _run(est, q_rows, qd_rows, f_rows=None, m_rows=None):
    n = len(q_rows)
    f_rows = np.zeros((n, 2)) if f_rows is None else f_rows
    m_rows = np.zeros(n) if m_rows is None else m_rows
    est.reset(DT)
    out = []
    for k in range(n):
        o = est.estimate(_obs(k * DT, q_rows[k], qd_rows[k], f_rows[k], m_rows[k]))
        out.append(np.concatenate([o.q_theta, o.q_theta_dot, o.wrist_force, [o.wrist_torque]]))
    return np.array(out)


def test_rate_observer_on_a_ramp_matches_its_closed_form():
    """Differenced rates of a ramp q = v t: the observer's rate error is v (1 - a)^k (1 + k a), a = w dt
    (the explicit recursion has a double pole at 1 - a; zero steady error); it is used once EVIDENCE_STEPS
    steps have shown the differencing, the sensed rate before."""
    est = SensorEstimator()  # rates "auto": the differenced channels are detected
    v = np.array([0.0, 0.3, -0.7, 1.1])  # theta0 does not move: never detected, its rate passes
    k = np.arange(60)
    q = np.outer(k * DT, v) + np.array([0.1, 0.5, 1.0, 1.0])
    qd = _differenced(q)
    qd[0] = 0.0  # the observer starts from the first sensed rate
    out = _run(est, q, qd)
    assert est.differenced.tolist() == [False, True, True, True]
    a = 2 * math.pi * est.rate_observer_hz * DT
    closed = np.outer((1 - a) ** k * (1 + k * a), v)
    E = EVIDENCE_STEPS
    np.testing.assert_allclose(v[1:] - out[E:, 5:8], closed[E:, 1:], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(out[:E, 4:8], qd[:E])
    np.testing.assert_array_equal(out[:, 4], qd[:, 0])
    np.testing.assert_array_equal(out[:, 0:4], q)  # angles pass (no delay option)


def test_rate_observer_smooths_quantised_differences():
    """A 20-bit encoder on a slow ramp (about two counts a step): differencing errs by up to res/dt; the
    observer's rate error is about half of it in rms (0.65 vs 1.34 mrad/s) and unbiased."""
    res, v = 2 * math.pi / 2**20, 0.0123
    k = np.arange(3000)
    q = np.zeros((k.size, 4))
    q[:, 1] = res * np.rint((0.4 + v * k * DT) / res)
    qd = _differenced(q)
    out = _run(SensorEstimator(), q, qd)
    err_diff, err_obs = qd[100:, 1] - v, out[100:, 5] - v
    assert np.sqrt(np.mean(err_obs**2)) < np.sqrt(np.mean(err_diff**2)) / 1.7
    assert abs(err_obs.mean()) < 1e-4


def test_ideal_readings_pass_through_bit_for_bit():
    """True rates (not the difference of the angles) and any wrist reading: the same floats out, every step."""
    rng = np.random.default_rng(3)
    n = 200
    t = np.arange(n) * DT
    q = np.column_stack([np.sin(3 * t + i) for i in range(4)])
    qd = np.column_stack([3 * np.cos(3 * t + i) for i in range(4)])
    f, m = rng.normal(size=(n, 2)), rng.normal(size=n)
    est = SensorEstimator()
    out = _run(est, q, qd, f, m)
    np.testing.assert_array_equal(out, np.column_stack([q, qd, f, m]))
    assert not est.differenced.any() and not est.lateral_filtered
    # a resting robot (rate 0, angle unchanged) is not evidence of differencing
    out = _run(est, np.ones((30, 4)), np.zeros((30, 4)))
    assert not est.differenced.any()


def test_lateral_lowpass_step_response():
    """fx and mz through the first-order low-pass: F (1 - (1 - alpha)^k); the axial fy unchanged."""
    est = SensorEstimator(lateral="on")
    n = 400
    f = np.tile([3.0, -2.0], (n, 1))
    f[0] = 0.0  # the filter starts at the first sample: 0, then a step
    m = np.full(n, 0.5)
    m[0] = 0.0
    out = _run(est, np.zeros((n, 4)), np.zeros((n, 4)), f, m)
    alpha = DT / (DT + 1 / (2 * math.pi * est.lateral_lowpass_hz))
    k = np.arange(n)
    np.testing.assert_allclose(out[:, 8], 3.0 * (1 - (1 - alpha) ** k), atol=1e-12)
    np.testing.assert_allclose(out[:, 10], 0.5 * (1 - (1 - alpha) ** k), atol=1e-12)
    np.testing.assert_array_equal(out[:, 9], f[:, 1])
    # "auto" engages it once a differenced rate is seen
    auto = SensorEstimator(lateral="auto")
    q = np.outer(np.arange(n) * DT, [0.0, 0.2, 0.2, 0.2])
    out = _run(auto, q, _differenced(q), f, m)
    E = EVIDENCE_STEPS
    assert auto.lateral_filtered and out[E - 1, 8] == 3.0
    assert abs(out[E, 8] - 3.0 * (1 - (1 - alpha) ** E)) < 1e-12


class _Inner:
    """A stand-in controller: records what it was given."""

    def __init__(self):
        self.delay_compensation, self.dt, self.seen, self.changed = False, None, [], 0

    def reset(self, belief=None, dt=None):
        self.dt = dt

    def compute(self, obs, ref):
        self.seen.append(self.delay_compensation)
        return np.zeros(4)

    def state(self):
        return {}

    def options_changed(self):
        self.changed += 1


def test_engage_switches_the_inner_option_on_evidence_only():
    """``engage`` is set from the step the evidence is complete, never with true rates, and undone by reset."""
    inner = _Inner()
    ctrl = EstimatedController(inner, SensorEstimator(), engage={"delay_compensation": True})
    n = 30
    q = np.outer(np.arange(n) * DT, [0.0, 0.2, -0.1, 0.3])
    true_rates = np.tile([0.0, 0.2, -0.1, 0.3], (n, 1)) + 1e-9  # not the difference of the angles
    for qd, expect in ((_differenced(q), [k >= EVIDENCE_STEPS for k in range(n)]), (true_rates, [False] * n)):
        ctrl.reset(None, DT)
        assert inner.delay_compensation is False and not ctrl.engaged
        inner.seen.clear()
        for k in range(n):
            ctrl.compute(_obs(k * DT, q[k], qd[k]), None)
        assert inner.seen == expect
        assert ctrl.state()["engaged"] == float(expect[-1])
        assert inner.changed == int(expect[-1])  # told once, when the options are set
        inner.changed = 0
    default = load_controller("nominal_rbf").controller
    low_passes = dict(zip(("wrist_lowpass_hz", "wrist_lowpass_lateral_hz"), ENGAGED_WRIST_LOWPASS_HZ))
    assert default.engage == {"delay_compensation": True, **low_passes} and default.inner.delay_compensation is False
    assert load_controller("nominal_rbf", {"delay_compensation": False}).controller.engage == low_passes
    off = {"delay_compensation": False, "wrist_lowpass_hz": 0.0, "wrist_lowpass_lateral_hz": 0.0}
    assert load_controller("nominal_rbf", off).controller.engage == {}


def test_known_delay_predicts_the_angles_forward():
    """Readings delay_s old with true (gyro) rates: the law sees q + delay_s q_dot, within d² of the present."""
    d = 0.003
    t = np.arange(200) * DT
    ph = np.arange(4)
    q_s, qd_s = np.sin(5 * (t - d)[:, None] + ph), 5 * np.cos(5 * (t - d)[:, None] + ph)
    out = _run(SensorEstimator(delay_s=d), q_s, qd_s)
    np.testing.assert_array_equal(out[:, 0:4], q_s + d * qd_s)
    assert np.abs(out[:, 0:4] - np.sin(5 * t[:, None] + ph)).max() < 25 * d**2
    np.testing.assert_array_equal(out[:, 4:8], qd_s)


def test_bad_estimator_options():
    with pytest.raises(ValueError, match="rates: unknown mode"):
        SensorEstimator(rates="kalman")
    with pytest.raises(ValueError, match="delay_s"):
        SensorEstimator(delay_s=-1e-3)
    with pytest.raises(ValueError, match="unknown option 'lag'"):
        load_controller("nominal_rbf", {"estimator": {"lag": 1.0}})
    ctrl = load_controller("nominal_rbf", {"estimator": {"lateral": "on", "delay_s": 0.001}}).controller
    assert isinstance(ctrl, EstimatedController) and ctrl.estimator.lateral == "on"


@pytest.mark.slow
def test_default_controller_meets_the_spec_with_realistic_sensors():
    """5.1 with [sensors] preset = "realistic", default options: success, the spec (x 1.5e-3 m, theta_t 3.7e-3 rad
    without the pre-stage: the 26 Hz mode of the delayed wrist feedforward), and the sliding force error (2.4 N
    above the floor with the raw differenced rates in the plug-inertia estimate, 0.03 N with the observer)."""
    raw = tomllib.loads(resolve_path("insertion_constant_friction").read_text())
    raw["sensors"] = {"preset": "realistic"}
    r = sr.run(parse_scenario(raw, "robust"))
    assert r.status == "ok" and r.metrics["success"]
    spec = r.metrics["spec"]
    assert spec["met"], spec["max_abs"]
    assert max(spec["max_abs"].values()) < 5e-4
    assert spec["controller_X_c"]["agrees"], spec["controller_X_c"]  # the testbed's X_c is the controller's
    assert abs(r.metrics["errors"]["force_n"]["sliding"]["excess_over_floor_n"]) < 0.1
    T = r.trajectory
    assert np.asarray(T["controller.rate_observed"])[-1].tolist() == [0.0, 1.0, 1.0, 1.0]  # theta0: gyro
    assert np.asarray(T["controller.engaged"])[-1] == 1.0  # the plug's inertia out of the wrist feedforward
    assert np.asarray(T["controller.lateral_filtered"])[-1] == 0.0


def test_engaged_low_passes_reach_the_compiled_law():
    """The pre-stage sets ``wrist_lowpass_hz`` mid-run; ``options_changed()`` repacks it into the kernel's record
    (a plain attribute write alone would leave the law unfiltered)."""
    inner = load_controller("nominal_rbf").controller.inner
    inner.reset(TABLE1, DT)
    assert inner._law["ff_alpha"][0] == 1.0 and inner._law["ff_alpha_lat"][0] == 1.0  # off until engaged
    inner.wrist_lowpass_hz, inner.wrist_lowpass_lateral_hz = ENGAGED_WRIST_LOWPASS_HZ
    inner.options_changed()
    for key, f in zip(("ff_alpha", "ff_alpha_lat"), ENGAGED_WRIST_LOWPASS_HZ):
        assert inner._law[key][0] == pytest.approx(DT / (DT + 1.0 / (2.0 * math.pi * f)), rel=1e-15)


def test_the_tip_compliance_is_at_rest_once_another_point_is_tracked():
    """A lateral contact force in a tip impedance stage switches the compliance on (s_tip moves); one step tracking
    the gripper turns it off and at rest, so a later tip stage starts from X_c = X_d (docs/controllers.md)."""
    from spacerobot_mj.controllers.interface import Reference
    from spacerobot_mj.model.kinematics import plug_pose

    ctrl = load_controller("nominal_rbf").controller
    ctrl.reset(TABLE1, DT)
    q = np.array([0.0, 0.8, 1.0, 1.2])
    X = plug_pose(TABLE1, q)

    def ref(tracked):
        n = np.array([0.0, 0.0, -1.0, 0.0])
        return Reference(X_d=X, X_d_dot=np.zeros(4), X_d_ddot=np.zeros(4), F_yd=5.0, axis=n, impedance="measured",
                         holding=True, stage_index=1, tracked=tracked)  # fmt: skip

    for k in range(200):  # 8 N across the axis for 0.2 s: far above the 3 N switch through its 10 Hz low-pass
        ctrl.compute(_obs(k * DT, q, np.zeros(4), f=(8.0, -5.0)), ref("plug_tip"))
    on = ctrl.state()
    assert on["compliant"] == 1.0 and abs(on["s_tip"][0]) > 1e-5
    ctrl.compute(_obs(0.2, q, np.zeros(4), f=(8.0, -5.0)), ref("gripper"))
    off = ctrl.state()
    assert off["compliant"] == 0.0 and np.all(off["s_tip"] == 0.0)


@pytest.mark.parametrize("base", ["insertion_constant_friction", "insertion_friction_jump", "extraction"])
def test_each_realistic_scenario_is_its_base_with_realistic_sensors(base):
    """scenarios/*_realistic.toml are 5.1-5.3 with [sensors] preset = "realistic" and a 2 ms delay, and nothing else:
    every other key equal to the base file's (a change to 5.2 that misses its realistic copy fails here)."""
    raw, real = (tomllib.loads(resolve_path(n).read_text()) for n in (base, f"{base}_realistic"))
    assert real.pop("sensors") == {"preset": "realistic", "delay_s": 0.002} and "sensors" not in raw
    assert real.pop("name") == f"{base}_realistic" and real.pop("description").startswith(raw.pop("description"))
    raw.pop("name")
    assert real == raw


@pytest.mark.slow
def test_the_pad_hole_never_switches_the_compliance_on_with_ideal_sensors():
    """5.2 (the pads clamp the plug from both sides; its floor contact at the end): the tip compliance never switches
    on, so the default's trajectory is bit for bit the stiff law's (docs/controllers.md)."""
    sc = sr.load_scenario("insertion_friction_jump")
    a = sr.run(sc)
    b = sr.run(sc, options={"compliance": {"enabled": False}})
    assert a.metrics["success"] and np.max(a.trajectory["controller.compliant"]) == 0.0
    assert np.array_equal(a.trajectory["X"], b.trajectory["X"]) and np.array_equal(
        a.trajectory["tau"], b.trajectory["tau"]
    )
