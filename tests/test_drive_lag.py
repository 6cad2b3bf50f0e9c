"""The default controller told that its drives lag: the ``actuators`` option of nominal_rbf (docs/controllers.md);
and that its sensors are late: the estimator's ``delay_s``.

Ideal sensors give the sensor pre-stage no evidence, so with the realistic ``[actuators]`` alone the default
keeps feeding the plug's inertia forward through a lagging loop; told the drives (the scenario's table), it takes
the plug's inertial wrench out from the first step. Told nothing, or instantaneous drives, it is the default.
A pure sensor delay with rate sensors (no differenced encoder) is the same case on the sensor side.
"""

import math
import tomllib

import pytest

import spacerobot_mj as sr
from spacerobot_mj.controllers import ENGAGED_WRIST_LOWPASS_HZ, ControllerError, drive_lag_s, load_controller
from spacerobot_mj.core.scenario import parse_scenario, resolve_path

#: What the pre-stage switches on besides the compensation once it sees real sensors (docs/controllers.md).
LOW_PASSES = dict(zip(("wrist_lowpass_hz", "wrist_lowpass_lateral_hz"), ENGAGED_WRIST_LOWPASS_HZ))

LAG_TOL = 1e-15  # delay + 1 / (2 pi f): one rounding of each term


def test_drive_lag_from_the_scenario_table():
    """The lag is the dead time plus the first-order time constant; the realistic preset's is 1 ms + 2.4 ms."""
    assert abs(drive_lag_s({"preset": "realistic"}) - (0.001 + 1 / (2 * math.pi * 66.0))) < LAG_TOL
    assert drive_lag_s({}) == 0.0 and drive_lag_s({"preset": "ideal", "resolution_nm": 0.5}) == 0.0
    assert drive_lag_s({"delay_s": 0.002}) == 0.002
    assert abs(drive_lag_s({"preset": "realistic", "delay_s": 0.0}) - 1 / (2 * math.pi * 66.0)) < LAG_TOL
    for bad, match in (
        ({"lag_s": 0.001}, "unknown option 'lag_s'"),
        ({"preset": "fast"}, "unknown preset 'fast'"),
        ({"delay_s": -0.001}, "actuators.delay_s"),
        ({"bandwidth_hz": float("nan")}, "actuators.bandwidth_hz"),
    ):
        with pytest.raises(ValueError, match=match):
            drive_lag_s(bad)
    with pytest.raises(ControllerError, match="unknown option 'lag_s'"):
        load_controller("nominal_rbf", {"actuators": {"lag_s": 0.001}})


def test_the_controllers_datasheets_name_the_simulated_drives_figures():
    """The controller's own copy of the drive classes (it does not read the simulator's presets) agrees with them:
    same classes, same delay and bandwidth, and the [actuators] keys it accepts are the scenario's."""
    from spacerobot_mj.controllers import DRIVE_DATASHEETS, DRIVE_KEYS
    from spacerobot_mj.core.sensing import ACTUATOR_PRESETS

    assert set(DRIVE_DATASHEETS) == set(ACTUATOR_PRESETS)
    for name, sheet in DRIVE_DATASHEETS.items():
        assert sheet == {k: ACTUATOR_PRESETS[name][k] for k in sheet}, name
    assert set(DRIVE_KEYS) == {*ACTUATOR_PRESETS["ideal"], "preset"}


def test_told_lag_engages_the_compensation_at_construction_only_if_it_lags():
    told = load_controller("nominal_rbf", {"actuators": {"preset": "realistic"}}).controller
    assert told.inner.delay_compensation is True and told.engage == LOW_PASSES
    for quiet in ({}, {"actuators": {}}, {"actuators": {"preset": "ideal", "resolution_nm": 0.01}}):
        c = load_controller("nominal_rbf", quiet).controller
        assert c.inner.delay_compensation is False and c.engage == {"delay_compensation": True, **LOW_PASSES}, quiet
    explicit = load_controller("nominal_rbf", {"actuators": {"delay_s": 0.001}, "delay_compensation": False})
    assert explicit.controller.inner.delay_compensation is False  # an explicit setting wins


@pytest.mark.slow
def test_told_drives_meet_the_spec_with_realistic_actuators():
    """5.1's free-space approach (prepare and close, 10 s) with [actuators] preset = "realistic" and ideal
    sensors: by default the lagging plug-inertia feedforward oscillates (x 4.3e-3 m, theta_t 9.4e-3 rad over the
    full run); told the scenario's table, the spec is met with the margin of the ideal run (~1e-5)."""
    raw = tomllib.loads(resolve_path("insertion_constant_friction").read_text())
    raw["actuators"] = {"preset": "realistic"}
    raw["duration_s"] = 10.0
    raw["stages"] = raw["stages"][:2]
    sc = parse_scenario(raw, "drive_lag")
    default = sr.run(sc, "nominal_rbf")
    told = sr.run(sc, "nominal_rbf", options={"actuators": raw["actuators"]})
    assert default.status == told.status == "ok"
    assert not default.metrics["spec"]["met"], default.metrics["spec"]["max_abs"]
    assert told.metrics["spec"]["met"] and max(told.metrics["spec"]["max_abs"].values()) < 1e-4


def test_told_sensor_delay_engages_the_compensation_at_construction():
    told = load_controller("nominal_rbf", {"estimator": {"delay_s": 0.002}}).controller
    assert told.inner.delay_compensation is True and told.engage == LOW_PASSES and told.estimator.delay_s == 0.002
    quiet = load_controller("nominal_rbf", {"estimator": {"delay_s": 0.0}}).controller
    assert quiet.inner.delay_compensation is False and quiet.engage == {"delay_compensation": True, **LOW_PASSES}
    explicit = load_controller("nominal_rbf", {"estimator": {"delay_s": 0.002}, "delay_compensation": False})
    assert explicit.controller.inner.delay_compensation is False  # an explicit setting wins


@pytest.mark.slow
def test_told_sensor_delay_meets_the_spec_with_gyro_rates():
    """5.1's free-space approach with a pure 2 ms sensor delay (rates from rate sensors: no evidence for the
    pre-stage): by default the delayed plug-inertia feedforward misses the spec; told the delay, it is met."""
    raw = tomllib.loads(resolve_path("insertion_constant_friction").read_text())
    raw["sensors"] = {"delay_s": 0.002}
    raw["duration_s"] = 10.0
    raw["stages"] = raw["stages"][:2]
    sc = parse_scenario(raw, "sensor_delay")
    default = sr.run(sc, "nominal_rbf")
    told = sr.run(sc, "nominal_rbf", options={"estimator": {"delay_s": 0.002}})
    assert default.status == told.status == "ok"
    assert not default.metrics["spec"]["met"], default.metrics["spec"]["max_abs"]
    assert told.metrics["spec"]["met"] and max(told.metrics["spec"]["max_abs"].values()) < 1e-4
