"""Sensors and actuators (spacerobot_mj.core.sensing): statistics, delay, seeds, filters, bad input."""

import math
import re

import numpy as np
import pytest

from spacerobot_mj.core.scenario import ScenarioError
from spacerobot_mj.core.sensing import (
    ACTUATOR_PRESETS,
    PRESETS,
    ActuatorModel,
    SensorSuite,
    parse_sensing,
)
from tests.helpers import imported

DT = 0.001  # control period of the bundled scenarios [s]
N_STATS = 20000  # samples for the statistics tests (the figure the requirement names)
# Relative error of a sample standard deviation is about 1/sqrt(2 N) = 0.5 % at N = 20000: 3 % is 6 sigma.
STD_REL_TOL = 0.03
# The acceptance bar for the mean of sensed - true force [N]; 6 sigma of the sample mean here is 0.06 * 6 / 141 = 0.003.
MEAN_TOL_N = 0.02
ROUND_OFF = 1e-12  # arithmetic of a few additions on values of order 1
# Discrete first-order low-pass vs the continuous time constant 1 / (2 pi f_c) at f_c dt = 0.01: 3 % apart.
TAU_REL_TOL = 0.05
CTRL_LO = np.array([-100.0, -100.0, -100.0, -50.0])  # models/space_robot/space_robot.xml ctrlrange [N·m]
CTRL_HI = -CTRL_LO
Q0 = np.array([0.0, math.pi / 6, math.pi / 3, math.pi / 3])


def sensors(table=None, dt=DT):
    return parse_sensing(table, None, "x.toml", dt).sensors


def actuators(table=None, dt=DT):
    return parse_sensing(None, table, "x.toml", dt).actuators


def truth(n):
    """n steps of smooth, varying true signals: q, qd (4), force (2), torque."""
    t = np.arange(n) * DT
    q = Q0 + 0.1 * np.sin(np.outer(t, [0.3, 1.0, 2.0, 3.0]))
    qd = 0.1 * np.cos(np.outer(t, [0.3, 1.0, 2.0, 3.0])) * [0.3, 1.0, 2.0, 3.0]
    f = np.stack([2.0 * np.sin(5 * t), 10.0 + np.cos(3 * t)], axis=1)
    m = 0.3 * np.sin(7 * t)
    return t, q, qd, f, m


def run(suite, n, signals=None):
    """Sensed q, qd, force, torque and the measured rows over n steps."""
    t, q, qd, f, m = signals or truth(n)
    out = [np.zeros((n, 4)), np.zeros((n, 4)), np.zeros((n, 2)), np.zeros(n)]
    meas = np.zeros((n, 11))
    for k in range(n):
        s = suite.sense(t[k], q[k], qd[k], f[k], m[k])
        for o, v in zip(out, s):
            o[k] = v
        meas[k] = suite.measured
    return (*out, meas)


# -- config -----------------------------------------------------------------------------------------------------
def test_absent_tables_are_ideal_and_the_suite_copies():
    cfg = parse_sensing(None, None, "x.toml", DT)
    assert cfg.sensors.ideal and cfg.sensors.preset == "ideal" and cfg.actuators.preset == "ideal"
    assert parse_sensing({}, {}, "x.toml", DT) == cfg
    suite = SensorSuite(cfg.sensors, 0, DT)
    assert suite.ideal
    q, qd, f = Q0.copy(), np.ones(4), np.array([1.0, 2.0])
    sq, sqd, sf, sm = suite.sense(0.0, q, qd, f, 0.5)
    assert np.array_equal(sq, q) and np.array_equal(sqd, qd) and np.array_equal(sf, f) and sm == 0.5
    assert not (np.shares_memory(sq, q) or np.shares_memory(sqd, qd) or np.shares_memory(sf, f))


def test_overrides_sit_on_the_preset():
    real = sensors({"preset": "realistic"})
    cfg = sensors({"preset": "realistic", "wrist_force": {"noise_std_n": 0.0}})
    assert cfg.wrist_force.noise_std_n == 0.0
    assert cfg.wrist_force.resolution_n == real.wrist_force.resolution_n == 0.0625
    assert cfg.joints == real.joints and cfg.delay_s == real.delay_s == 0.001
    # Without a preset, one key changes alone from ideal.
    one = sensors({"wrist_force": {"bias_n": [0.5, 0.0]}})
    assert one.wrist_force.bias_n == (0.5, 0.0) and one.wrist_force.noise_std_n == 0.0 and one.delay_s == 0.0
    act = actuators({"preset": "realistic", "delay_s": 0.0})
    assert act.delay_s == 0.0 and act.bandwidth_hz == ACTUATOR_PRESETS["realistic"]["bandwidth_hz"]


def test_legacy_wrist_noise_n_is_white_wrist_force_noise():
    cfg = sensors({"wrist_noise_n": 0.2})
    assert cfg.wrist_force.noise_std_n == 0.2 and not cfg.ideal
    assert cfg.wrist_force.resolution_n == 0.0 and cfg.delay_s == 0.0 and cfg.joints == sensors().joints


def test_every_realistic_figure_is_in_the_docs():
    """docs/sensing.md carries each preset number beside its source."""
    from pathlib import Path

    text = (Path(__file__).resolve().parents[1] / "docs" / "sensing.md").read_text(encoding="utf-8")
    names = ["sensors.delay_s"] + [f"actuators.{k}" for k in ACTUATOR_PRESETS["realistic"]]
    names += [
        f"{t}.{k}" for t in ("wrist_force", "wrist_torque", "joints", "attitude") for k in PRESETS["realistic"][t]
    ]
    for name in names:
        assert f"`{name}`" in text, name


# -- statistics and delay ---------------------------------------------------------------------------------------
def test_force_noise_and_bias_statistics_with_a_pure_delay():
    std, bias = 0.06, (0.3, -0.2)
    cfg = sensors({"delay_s": 0.003, "wrist_force": {"noise_std_n": std, "bias_n": list(bias)}})
    t, q, qd, f, m = truth(N_STATS)
    sq, sqd, sf, sm, meas = run(SensorSuite(cfg, 7, DT), N_STATS, (t, q, qd, f, m))
    err = sf[3:] - f[:-3]  # sensed(t) - true(t - 3 ms)
    assert np.allclose(meas[3:, 8:10], f[:-3], atol=0, rtol=0)
    for axis in range(2):
        assert abs(err[:, axis].std() / std - 1.0) < STD_REL_TOL
        assert abs(err[:, axis].mean() - bias[axis]) < MEAN_TOL_N
    # Nothing else is touched: angles, rates and torque are the true ones 3 steps earlier, exactly.
    assert np.array_equal(sq[3:], q[:-3]) and np.array_equal(sqd[3:], qd[:-3]) and np.array_equal(sm[3:], m[:-3])


@pytest.mark.parametrize("k", [0, 1, 3, 10])
def test_pure_delay_is_k_steps_and_starts_from_the_initial_value(k):
    n = 200
    t, q, qd, f, m = truth(n)
    sq, sqd, sf, sm, _ = run(SensorSuite(sensors({"delay_s": k * DT}), 0, DT), n)
    assert np.abs(sq[k:] - q[: n - k]).max() <= ROUND_OFF
    assert np.array_equal(sq[k:], q[: n - k]) and np.array_equal(sf[k:], f[: n - k])
    assert np.array_equal(sqd[k:], qd[: n - k]) and np.array_equal(sm[k:], m[: n - k])
    assert np.array_equal(sq[:k], np.repeat(q[:1], k, axis=0))


def test_delay_with_another_control_period():
    sq, *_ = run(SensorSuite(sensors({"delay_s": 0.004}, dt=0.002), 0, 0.002), 50)
    q = truth(50)[1]
    assert np.array_equal(sq[2:], q[:-2])


# -- seeds and streams ------------------------------------------------------------------------------------------
NOISY = {
    "wrist_force": {"noise_std_n": 0.06},
    "wrist_torque": {"noise_std_nm": 0.001},
    "joints": {"noise_std_rad": 1e-5, "rate": "gyro", "rate_noise_std_rad_s": 1e-3},
    "attitude": {"noise_std_rad": 2e-5, "rate_noise_std_rad_s": 1e-4},
}


def test_same_seed_same_noise_other_seed_other_noise_reset_replays():
    cfg = sensors(NOISY)
    a = run(SensorSuite(cfg, 3, DT), 500)
    b = run(SensorSuite(cfg, 3, DT), 500)
    c = run(SensorSuite(cfg, 4, DT), 500)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
    for x, z in zip(a[:4], c[:4]):
        assert not np.array_equal(x, z)
    suite = SensorSuite(cfg, 3, DT)
    run(suite, 123)
    suite.reset()
    for x, y in zip(run(suite, 500), a):
        assert np.array_equal(x, y)


def test_streams_are_independent():
    """Switching other sensors on leaves the wrist-force noise, and each stream's, unchanged."""
    alone = run(SensorSuite(sensors({"wrist_force": {"noise_std_n": 0.06}}), 5, DT), 300)[2]
    every = run(SensorSuite(sensors(NOISY), 5, DT), 300)[2]
    assert np.array_equal(alone, every)
    jt = run(SensorSuite(sensors({"joints": NOISY["joints"]}), 5, DT), 300)
    ev = run(SensorSuite(sensors(NOISY), 5, DT), 300)
    assert np.array_equal(jt[0][:, 1:], ev[0][:, 1:]) and np.array_equal(jt[1][:, 1:], ev[1][:, 1:])
    # The streams differ from one another (no two sensors share a stream).
    fx_noise = every[:, 0] - truth(300)[3][:, 0]
    th1_noise = (ev[0][:, 1] - truth(300)[1][:, 1]) / 1e-5 * 0.06
    assert not np.allclose(fx_noise, th1_noise)


def test_noise_does_not_depend_on_the_block_size():
    cfg = sensors(NOISY)
    a = run(SensorSuite(cfg, 11, DT, block=7), 100)
    b = run(SensorSuite(cfg, 11, DT), 100)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)


def test_attitude_and_joints_are_separate_models():
    n = 2000
    t, q, qd, f, m = truth(n)
    sq, sqd, *_ = run(SensorSuite(sensors({"joints": NOISY["joints"]}), 0, DT), n)
    assert np.array_equal(sq[:, 0], q[:, 0]) and np.array_equal(sqd[:, 0], qd[:, 0])
    bias = 1e-3
    att = {"noise_std_rad": 2e-5, "rate_noise_std_rad_s": 1e-4, "rate_bias_rad_s": bias}
    sq, sqd, *_ = run(SensorSuite(sensors({"attitude": att}), 0, DT), n)
    assert np.array_equal(sq[:, 1:], q[:, 1:]) and np.array_equal(sqd[:, 1:], qd[:, 1:])
    assert abs((sq[:, 0] - q[:, 0]).std() / 2e-5 - 1) < 4 * STD_REL_TOL  # n = 2000: sigma of the std 1.6 %
    assert abs((sqd[:, 0] - qd[:, 0]).mean() - bias) < 6 * 1e-4 / math.sqrt(n)


# -- filters, quantisation, rates -------------------------------------------------------------------------------
def test_quantisation_after_noise():
    res = 0.0625
    n = 2000
    sf = run(SensorSuite(sensors({"wrist_force": {"resolution_n": res}}), 0, DT), n)[2]
    f = truth(n)[3]
    assert np.allclose(sf / res, np.rint(sf / res), rtol=0, atol=1e-9)
    assert np.abs(sf - f).max() <= res / 2 + ROUND_OFF
    # With noise of about one step, the quantised mean tracks the input finer than the step (dither).
    cfg = sensors({"wrist_force": {"resolution_n": res, "noise_std_n": res}})
    const = (np.arange(N_STATS) * DT, np.tile(Q0, (N_STATS, 1)), np.zeros((N_STATS, 4)),
             np.tile([0.02, 0.0], (N_STATS, 1)), np.zeros(N_STATS))  # fmt: skip
    sf = run(SensorSuite(cfg, 0, DT), N_STATS, const)[2]
    assert np.allclose(sf / res, np.rint(sf / res), rtol=0, atol=1e-9)  # the noisy value is what is quantised
    assert abs(sf[:, 0].mean() - 0.02) < 6 * res / math.sqrt(N_STATS)


def test_lowpass_step_response():
    fc = 10.0
    n = 200
    step = np.zeros((n, 2))
    step[1:, :] = [1.0, 0.0]
    sig = (np.arange(n) * DT, np.tile(Q0, (n, 1)), np.zeros((n, 4)), step, np.zeros(n))
    y = run(SensorSuite(sensors({"wrist_force": {"lowpass_hz": fc}}), 0, DT), n, sig)[2][:, 0]
    alpha = DT / (DT + 1 / (2 * math.pi * fc))
    assert np.allclose(y[1:], 1 - (1 - alpha) ** np.arange(1, n), rtol=0, atol=ROUND_OFF)
    tau = 1 / (2 * math.pi * fc)
    k63 = np.argmax(y >= 1 - math.exp(-1))  # first step at 63 %
    assert abs((k63 - 1) * DT / tau - 1) < TAU_REL_TOL + DT / tau


def test_lowpass_starts_at_the_first_sample():
    n = 20
    sig = (np.arange(n) * DT, np.tile(Q0, (n, 1)), np.zeros((n, 4)), np.tile([3.0, -1.0], (n, 1)), np.full(n, 0.2))
    cfg = sensors({"wrist_force": {"lowpass_hz": 5.0}, "wrist_torque": {"lowpass_hz": 5.0}})
    _, _, sf, sm, _ = run(SensorSuite(cfg, 0, DT), n, sig)
    assert np.allclose(sf, sig[3], rtol=0, atol=ROUND_OFF) and np.allclose(sm, 0.2, rtol=0, atol=ROUND_OFF)


def test_rates_by_difference_of_the_sensed_angles():
    n = 500
    t, q, qd, f, m = truth(n)
    sq, sqd, *_ = run(SensorSuite(sensors({"joints": {"rate": "difference"}}), 0, DT), n)
    assert np.array_equal(sqd[0, 1:], qd[0, 1:])  # no previous angle at the first step
    assert np.allclose(sqd[1:, 1:], np.diff(q[:, 1:], axis=0) / DT, rtol=0, atol=1e-9)
    res = 2 * math.pi / 2**20
    cfg = sensors({"joints": {"rate": "difference", "resolution_rad": res}})
    sq, sqd, *_ = run(SensorSuite(cfg, 0, DT), n)
    assert np.allclose(sqd[1:, 1:], np.diff(sq[:, 1:], axis=0) / DT, rtol=0, atol=1e-9)
    assert np.allclose(np.round(sqd[1:, 1:] * DT / res), sqd[1:, 1:] * DT / res, atol=1e-6)  # whole steps / dt


# -- actuators --------------------------------------------------------------------------------------------------
def test_ideal_actuator_is_the_model_clip():
    act = ActuatorModel(actuators(), DT, CTRL_LO, CTRL_HI)
    assert act.ideal
    tau = np.array([1.0, -2.0, 3.0, -4.0])
    assert np.array_equal(act.apply(tau), tau) and not act.limit_hit
    assert np.array_equal(act.apply(np.array([150.0, 0, 0, -60])), [100.0, 0, 0, -50]) and act.limit_hit
    out = np.zeros(4)
    act.apply(tau, out=out)
    assert np.array_equal(out, tau)
    act.apply(np.array([np.nan, 0, 0, 0]))
    assert act.limit_hit


def test_actuator_delay_bandwidth_resolution_and_limit():
    k = 2
    act = ActuatorModel(actuators({"delay_s": k * DT}), DT, CTRL_LO, CTRL_HI)
    cmds = np.random.default_rng(0).uniform(-40, 40, (50, 4))
    got = np.array([act.apply(c) for c in cmds])
    assert np.array_equal(got[:k], np.zeros((k, 4))) and np.array_equal(got[k:], cmds[:-k])
    bw = 50.0
    act = ActuatorModel(actuators({"bandwidth_hz": bw}), DT, CTRL_LO, CTRL_HI)
    y = np.array([act.apply(np.full(4, 10.0))[0] for _ in range(100)])
    alpha = DT / (DT + 1 / (2 * math.pi * bw))
    assert np.allclose(y, 10 * (1 - (1 - alpha) ** np.arange(1, 101)), rtol=0, atol=1e-12)
    act = ActuatorModel(actuators({"resolution_nm": 0.01}), DT, CTRL_LO, CTRL_HI)
    assert np.allclose(act.apply(np.array([1.234, -0.005001, 0.0, 49.999])), [1.23, -0.01, 0.0, 50.0], atol=1e-12)
    # Limit before the lag: after a long saturation the torque leaves the limit at once (no wind-up).
    act = ActuatorModel(actuators({"bandwidth_hz": bw, "torque_limit_nm": [10, 10, 10, 10]}), DT, CTRL_LO, CTRL_HI)
    for _ in range(500):
        act.apply(np.full(4, 1e4))
    assert act.limit_hit and np.allclose(act.apply(np.zeros(4)), 10 * (1 - alpha), atol=1e-9)
    assert not act.limit_hit
    act.reset()
    assert np.array_equal(act.apply(np.ones(4)), alpha * np.ones(4))


def test_torque_limit_above_the_model_range_is_an_error():
    with pytest.raises(ScenarioError, match=r"^x\.toml: actuators\.torque_limit_nm: .*ctrlrange"):
        ActuatorModel(actuators({"torque_limit_nm": [100, 100, 100, 60]}), DT, CTRL_LO, CTRL_HI, "x.toml")


# -- bad input --------------------------------------------------------------------------------------------------
BAD = [
    ({"wrist_force": {"noise_std_n": -0.1}}, None, "sensors.wrist_force.noise_std_n", "must be >= 0"),
    ({"wrist_noise_n": -1}, None, "sensors.wrist_noise_n", "must be >= 0"),
    ({"delay_s": 0.0015}, None, "sensors.delay_s", "multiple of the control period"),
    ({"delay_s": -0.001}, None, "sensors.delay_s", "must be >= 0"),
    ({"wrist_force": {"bias_n": [0.1]}}, None, "sensors.wrist_force.bias_n", "list of 2 numbers"),
    ({"wrist_force": {"bias_n": 0.1}}, None, "sensors.wrist_force.bias_n", "list of 2 numbers"),
    ({"preset": "realstic"}, None, "sensors.preset", "unknown preset 'realstic' \\(did you mean 'realistic'\\?\\)"),
    (None, {"preset": "fast"}, "actuators.preset", "unknown preset"),
    ({"wrist_forse": {}}, None, "sensors.wrist_forse", "unknown key \\(did you mean 'wrist_force'\\?\\)"),
    ({"joints": {"noise_std": 1e-5}}, None, "sensors.joints.noise_std", "did you mean 'noise_std_rad'"),
    ({"joints": {"rate": "tacho"}}, None, "sensors.joints.rate", "must be one of difference, gyro"),
    ({"attitude": {"noise_std_rad": "1e-5"}}, None, "sensors.attitude.noise_std_rad", "expected a number"),
    ({"attitude": {"rate_noise_std_rad_s": float("nan")}}, None, "sensors.attitude.rate_noise_std_rad_s", "finite"),
    ({"wrist_torque": {"resolution_nm": -1}}, None, "sensors.wrist_torque.resolution_nm", "must be >= 0"),
    ({"wrist_torque": {"lowpass_hz": -5}}, None, "sensors.wrist_torque.lowpass_hz", "must be >= 0"),
    ({"wrist_noise_n": 0.1, "wrist_force": {"noise_std_n": 0.1}}, None, "sensors.wrist_noise_n", "not both"),
    ({"joints": 3}, None, "sensors.joints", "expected a table"),
    (None, {"delay_s": 0.0025}, "actuators.delay_s", "multiple of the control period"),
    (None, {"torque_limit_nm": [100, 100, 100]}, "actuators.torque_limit_nm", "list of 4 numbers"),
    (None, {"torque_limit_nm": [100, 100, 100, 0]}, "actuators.torque_limit_nm[3]", "must be >="),
    (None, {"bandwidth_hz": -1}, "actuators.bandwidth_hz", "must be >= 0"),
    (None, {"bandwith_hz": 10}, "actuators.bandwith_hz", "did you mean 'bandwidth_hz'"),
]


@pytest.mark.parametrize("s, a, key, problem", BAD, ids=[b[2] + ":" + b[3][:20] for b in BAD])
def test_bad_input_is_a_one_line_scenario_error(s, a, key, problem):
    with pytest.raises(ScenarioError) as exc:
        parse_sensing(s, a, "x.toml", DT)
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"x.toml: {key}: "), msg
    assert re.search(problem, msg), msg


def test_valid_keys_are_listed():
    with pytest.raises(ScenarioError, match="valid keys: noise_std_n, bias_n, resolution_n, lowpass_hz"):
        parse_sensing({"wrist_force": {"gain": 1}}, None, "x.toml", DT)


def test_does_not_import_mujoco():
    assert imported("import spacerobot_mj.core.sensing") == []


def test_models_check_the_delay_against_their_own_control_period():
    """A config parsed for one control period, used at another where its delay is not a whole number of steps."""
    with pytest.raises(ValueError, match="not a multiple of the control period"):
        SensorSuite(sensors({"delay_s": 0.003}), 0, 0.002)
    with pytest.raises(ValueError, match="not a multiple of the control period"):
        ActuatorModel(actuators({"delay_s": 0.001}), 0.002, CTRL_LO, CTRL_HI)
    assert SensorSuite(sensors({"delay_s": 0.004}), 0, 0.002).delay_steps == 2
