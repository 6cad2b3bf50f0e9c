"""Sensing in the run loop: the controller gets the sensed values, the trajectory keeps true and sensed, the
noise follows the seed, a delay is a pure delay, metrics stay on the true state."""

import numpy as np
import pytest

import spacerobot_mj as sr
from spacerobot_mj.core.scenario import ScenarioError, parse_scenario
from tests.helpers import hold_scenario

STD_TOL = 0.10  # the bar: the set standard deviation within 10 %
MEAN_TOL_N = 0.02  # the bar: the set bias within 0.02 N
DELAY_TOL = 0.0  # a pure delay: the sensed angles are the true ones k steps earlier, exactly


def _scenario(sensors, actuators=None, duration=4.0):
    raw = hold_scenario("nominal_rbf", duration=duration)
    raw["sensors"] = sensors
    if actuators is not None:
        raw["actuators"] = actuators
    return parse_scenario(raw, "hold.toml")


class _Seen:
    """Records what the controller is given (to check that the loop passes the sensed values on)."""

    def __init__(self):
        self.q = []
        self.f = []

    def compute(self, obs, ref):
        self.q.append(obs.q_theta.copy())
        self.f.append(obs.wrist_force.copy())
        return np.array([0.0, 0.5, -0.3, 0.2])  # the robot moves, so a delay shows


@pytest.mark.slow
def test_noise_and_bias_have_the_set_statistics_and_follow_the_seed():
    sc = _scenario({"wrist_force": {"noise_std_n": 0.2, "bias_n": [0.3, -0.5]}})
    a, b, c = sr.run(sc), sr.run(sc), sr.run(sc, seed=7)
    T = a.trajectory
    d = T["sensed.wrist_force"] - T["true.wrist_force"]
    assert np.all(np.abs(d.std(axis=0) / 0.2 - 1.0) <= STD_TOL), d.std(axis=0)
    assert np.all(np.abs(d.mean(axis=0) - [0.3, -0.5]) <= MEAN_TOL_N), d.mean(axis=0)
    np.testing.assert_array_equal(T["sensed.wrist_force"], b.trajectory["sensed.wrist_force"])
    assert not np.array_equal(T["sensed.wrist_force"], c.trajectory["sensed.wrist_force"])
    assert np.array_equal(T["sensed.q_theta"], T["true.q_theta"])  # only the force sensor was set


def test_a_pure_delay_gives_the_controller_the_true_values_k_steps_earlier():
    sc = _scenario({"delay_s": 0.003})
    seen = _Seen()
    r = sr.run(sc, controller=seen)
    T = r.trajectory
    q_true, q_sensed = T["true.q_theta"], T["sensed.q_theta"]
    assert np.abs(q_sensed[3:] - q_true[:-3]).max() <= DELAY_TOL
    assert np.abs(q_true[3:] - q_true[:-3]).max() > 1e-4  # the robot moves: the check can fail
    np.testing.assert_array_equal(np.array(seen.q), q_sensed)  # what the controller was given
    np.testing.assert_array_equal(np.array(seen.f), T["sensed.wrist_force"])


def test_metrics_are_on_the_true_state_with_the_sensed_force_beside():
    biased = sr.run(_scenario({"wrist_force": {"bias_n": [0.0, 1.0]}}, duration=3.0))
    ideal = sr.run(_scenario({}, duration=3.0))
    assert biased.metrics["sensing"]["ideal"] is False and ideal.metrics["sensing"]["ideal"] is True
    assert {"rms", "max", "mean"} <= set(biased.metrics["errors"]["force_sensed_n"])
    Ti, Tb = ideal.trajectory, biased.trajectory
    np.testing.assert_array_equal(Ti["F_meas_sensed"], Ti["F_meas"])
    # the true wrist force stays the truth; the 1 N bias shows in the sensed channel only
    assert np.abs(Tb["F_meas_sensed"] - Tb["F_meas"]).mean() > 0.5
    np.testing.assert_allclose(Tb["sensed.wrist_force"] - Tb["true.wrist_force"], [[0.0, 1.0]] * len(Tb["t"]))


def test_actuator_delay_and_limit_reach_the_plant():
    sc = _scenario({}, {"delay_s": 0.002, "torque_limit_nm": [5.0, 5.0, 5.0, 5.0]}, duration=3.0)
    r = sr.run(sc)
    T = r.trajectory
    assert np.abs(T["tau"]).max() <= 5.0
    cmd = np.clip(T["tau_cmd"], -5.0, 5.0)
    np.testing.assert_allclose(T["tau"][2:], cmd[:-2], rtol=0, atol=1e-12)
    assert np.all(T["tau"][:2] == 0.0)


@pytest.mark.parametrize(
    "sensors, expect",
    [
        ({"preset": "perfect"}, "sensors.preset"),
        ({"delay_s": 0.0015}, "must be a multiple of the control period"),
        ({"wrist_force": {"noise_std_n": -1.0}}, "noise_std_n"),
        ({"wrist_force": {"bias_n": [0.1]}}, "bias_n"),
        ({"joints": {"resolutoin_rad": 1e-6}}, "did you mean"),
    ],
)
def test_bad_sensing_tables_are_one_line_errors(sensors, expect):
    with pytest.raises(ScenarioError, match=expect) as e:
        _scenario(sensors)
    assert "\n" not in str(e.value)


class _Huge:
    def __init__(self, value):
        self.value = value

    def compute(self, obs, ref):
        return np.full(4, self.value)


@pytest.mark.parametrize("actuators", [None, {"torque_limit_nm": [100.0, 100.0, 100.0, 50.0]}, {"preset": "realistic"}])
def test_saturation_and_non_finite_torques_are_caught_behind_an_actuator_model(actuators):
    sc = _scenario({}, actuators, duration=2.5)
    inf = sr.run(sc, controller=_Huge(np.inf))
    assert inf.status == "diverged" and "non-finite torque at step 0" in inf.message
    huge = sr.run(sc, controller=_Huge(1e9))
    assert huge.status == "diverged" and "saturated" in huge.message
