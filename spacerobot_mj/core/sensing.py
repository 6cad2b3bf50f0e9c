"""Sensors and actuators between the ground truth and the controller: what a real robot would sense and apply.

The loop hands the true signals of a control step to :class:`SensorSuite` and the controller sees only what
comes out; the controller's torque goes through :class:`ActuatorModel` before it reaches the plant. Both are
configured by the ``[sensors]`` and ``[actuators]`` tables of a scenario (:func:`parse_sensing`, strict, into
frozen dataclasses; docs/sensing.md). Numpy only: this module sits on the controller side of the boundary
(observations in, torques out) and never imports MuJoCo.

Which table models which signal::

    theta0                carrier attitude [rad]          [sensors.attitude] (star tracker)
    theta0_dot            carrier rate [rad/s]            [sensors.attitude] (gyro)
    theta1..theta3        joint angles [rad]              [sensors.joints] (encoders)
    theta1_dot..3_dot     joint rates [rad/s]             [sensors.joints] ("difference" or "gyro")
    fx, fy                wrist force, wrist frame [N]    [sensors.wrist_force]
    mz                    wrist torque [N·m]              [sensors.wrist_torque]

Per step: true -> delay line -> + bias + noise -> first-order low-pass -> quantisation (-> rates by difference).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, replace

import numpy as np

from .errors import ScenarioError

__all__ = [
    "PRESETS",
    "ACTUATOR_PRESETS",
    "STREAMS",
    "WristForceConfig",
    "WristTorqueConfig",
    "JointsConfig",
    "AttitudeConfig",
    "SensorsConfig",
    "ActuatorsConfig",
    "SensingConfig",
    "parse_sensing",
    "SensorSuite",
    "ActuatorModel",
]

#: Per-sensor random streams: child ``i`` of ``numpy.random.SeedSequence(seed)`` feeds ``STREAMS[i]``. The order
#: is fixed (append only): a child's stream depends on its index alone, so switching one sensor on or adding a
#: stream at the end never changes another sensor's noise.
STREAMS = ("wrist_force", "wrist_torque", "joint_angles", "joint_rates", "attitude", "attitude_rate")

#: Presets, in the TOML form of the tables (sources of every "realistic" figure: docs/sensing.md).
PRESETS: dict[str, dict] = {
    "ideal": {
        "delay_s": 0.0,
        "wrist_force": {"noise_std_n": 0.0, "bias_n": [0.0, 0.0], "resolution_n": 0.0, "lowpass_hz": 0.0},
        "wrist_torque": {"noise_std_nm": 0.0, "bias_nm": 0.0, "resolution_nm": 0.0, "lowpass_hz": 0.0},
        "joints": {"noise_std_rad": 0.0, "resolution_rad": 0.0, "rate": "gyro", "rate_noise_std_rad_s": 0.0},
        "attitude": {"noise_std_rad": 0.0, "rate_noise_std_rad_s": 0.0, "rate_bias_rad_s": 0.0},
    },
    "realistic": {
        "delay_s": 0.001,  # one 1 kHz control period of sample-and-hold and bus (class estimate)
        # ATI Mini45 (SI-145-5): force resolution 1/16 N, torque 1/752 N·m; noise of the order of the resolution.
        "wrist_force": {"noise_std_n": 0.06, "bias_n": [0.0, 0.0], "resolution_n": 0.0625, "lowpass_hz": 500.0},
        "wrist_torque": {"noise_std_nm": 0.0013, "bias_nm": 0.0, "resolution_nm": 1 / 752, "lowpass_hz": 500.0},
        # A 20-bit absolute joint encoder (2 pi / 2**20 rad), rates by differencing it at the control rate.
        "joints": {
            "noise_std_rad": 0.0,
            "resolution_rad": 2 * math.pi / 2**20,
            "rate": "difference",
            "rate_noise_std_rad_s": 0.0,
        },
        # Star tracker 5 arcsec (1 sigma) about the in-plane axis; fibre-optic gyro: angle random walk
        # 0.01 deg/sqrt(h) as white noise per 1 ms sample, bias stability 0.08 deg/h as a constant offset.
        "attitude": {"noise_std_rad": 2.4e-5, "rate_noise_std_rad_s": 9.2e-5, "rate_bias_rad_s": 3.9e-7},
    },
}

ACTUATOR_PRESETS: dict[str, dict] = {
    "ideal": {"torque_limit_nm": None, "bandwidth_hz": 0.0, "resolution_nm": 0.0, "delay_s": 0.0},
    # The paper's torque limits (the MJCF ctrlrange), a measured joint torque bandwidth of 66 Hz, a current
    # reference of about 14 bits over +-100 N·m, 1 ms of latency.
    "realistic": {
        "torque_limit_nm": [100.0, 100.0, 100.0, 50.0],
        "bandwidth_hz": 66.0,
        "resolution_nm": 0.01,
        "delay_s": 0.001,
    },
}

RATE_SOURCES = ("difference", "gyro")
SENSOR_KEYS = ("preset", "delay_s", "wrist_noise_n", "wrist_force", "wrist_torque", "joints", "attitude")
ACTUATOR_KEYS = ("preset", "torque_limit_nm", "bandwidth_hz", "resolution_nm", "delay_s")
MAX_DELAY_S = 1.0  # longer than any latency of interest; bounds the ring buffer
MULTIPLE_TOL = 1e-6  # relative slack of "delay_s is a whole number of control periods" (0.003 / 0.001 = 2.9999...)


# -- configuration -----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class WristForceConfig:
    """The wrist force sensor, (fx, fy) in its own (wrist/plug) frame.

    Attributes:
        noise_std_n: white noise per axis, before the low-pass [N].
        bias_n: (fx, fy) offset of an untared sensor [N].
        resolution_n: quantisation step (0 = none) [N].
        lowpass_hz: cut-off of a first-order low-pass (0 = off) [Hz].
    """

    noise_std_n: float
    bias_n: tuple[float, float]
    resolution_n: float
    lowpass_hz: float


@dataclass(frozen=True)
class WristTorqueConfig:
    """The wrist torque sensor (about the sensor's z, counter-clockwise positive); fields as WristForceConfig [N·m]."""

    noise_std_nm: float
    bias_nm: float
    resolution_nm: float
    lowpass_hz: float


@dataclass(frozen=True)
class JointsConfig:
    """Joint encoders of theta1..theta3.

    Attributes:
        noise_std_rad: white angle noise, before quantisation [rad].
        resolution_rad: encoder step (0 = none) [rad].
        rate: "difference" (backward difference of the sensed angles over the control period) or "gyro"
            (a rate sensor: the true rate plus white noise).
        rate_noise_std_rad_s: white noise of the "gyro" rate [rad/s].
    """

    noise_std_rad: float
    resolution_rad: float
    rate: str
    rate_noise_std_rad_s: float


@dataclass(frozen=True)
class AttitudeConfig:
    """Carrier attitude theta0 (star tracker) and its rate (gyro).

    Attributes:
        noise_std_rad: white attitude noise [rad].
        rate_noise_std_rad_s: white rate noise per sample [rad/s] (angle random walk / sqrt(control period)).
        rate_bias_rad_s: constant rate offset [rad/s].
    """

    noise_std_rad: float
    rate_noise_std_rad_s: float
    rate_bias_rad_s: float


@dataclass(frozen=True)
class SensorsConfig:
    """The ``[sensors]`` table. ``delay_s``: age of what the controller receives [s], a multiple of the control
    period: sensed(t) = measured(t - delay_s)."""

    preset: str
    delay_s: float
    wrist_force: WristForceConfig
    wrist_torque: WristTorqueConfig
    joints: JointsConfig
    attitude: AttitudeConfig

    @property
    def ideal(self) -> bool:
        """True if the controller gets the true signals exactly (the suite then only copies them)."""
        return replace(self, preset="ideal") == _IDEAL_SENSORS


@dataclass(frozen=True)
class ActuatorsConfig:
    """The ``[actuators]`` table.

    Attributes:
        preset: "ideal" or "realistic" (the starting point of the overrides).
        torque_limit_nm: |tau_i| limits (4) [N·m]; None = the model's ctrlrange.
        bandwidth_hz: first-order cut-off of the torque response (0 = instantaneous) [Hz].
        resolution_nm: torque quantisation step (0 = none) [N·m].
        delay_s: age of the torque that reaches the joints [s], a multiple of the control period.
    """

    preset: str
    torque_limit_nm: tuple[float, float, float, float] | None
    bandwidth_hz: float
    resolution_nm: float
    delay_s: float


@dataclass(frozen=True)
class SensingConfig:
    """Both tables, validated. ``source``: the scenario file (for error messages raised later)."""

    sensors: SensorsConfig
    actuators: ActuatorsConfig
    source: str = ""


def _err(src: str, key: str, problem: str) -> ScenarioError:
    return ScenarioError(f"{src}: {key}: {problem}")


def _keys(src: str, where: str, table, valid: tuple[str, ...]) -> dict:
    if not isinstance(table, dict):
        raise _err(src, where, f"expected a table, got {type(table).__name__} {table!r}")
    for k in table:
        if k not in valid:
            near = difflib.get_close_matches(k, valid, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise _err(src, f"{where}.{k}", f"unknown key{hint}; valid keys: {', '.join(valid)}")
    return table


def _num(src: str, key: str, v, lo: float = 0.0, hi: float = math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _err(src, key, f"expected a number, got {type(v).__name__} {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise _err(src, key, f"must be finite, got {v}")
    if v < lo or v > hi:
        raise _err(src, key, f"must be >= {lo}, got {v}" if v < lo else f"must be <= {hi}, got {v}")
    return v


def _vec(src: str, key: str, v, n: int, what: str, lo: float = -math.inf, hi: float = math.inf) -> tuple:
    if not isinstance(v, list) or len(v) != n:
        got = f"{len(v)} numbers" if isinstance(v, list) else repr(v)
        raise _err(src, key, f"expected a list of {n} numbers [{what}], got {got}")
    return tuple(_num(src, f"{key}[{i}]", x, lo, hi) for i, x in enumerate(v))


def _delay(src: str, key: str, v, dt: float) -> float:
    d = _num(src, key, v, 0.0, MAX_DELAY_S)
    k = d / dt
    if abs(k - round(k)) > MULTIPLE_TOL * max(1.0, k):
        raise _err(src, key, f"must be a multiple of the control period control.dt_s = {dt} s, got {d} s")
    return d


def _preset(src: str, where: str, table: dict, presets: dict) -> str:
    name = table.get("preset", "ideal")
    if name not in presets:
        near = difflib.get_close_matches(str(name), presets, n=1)
        hint = f" (did you mean {near[0]!r}?)" if near else ""
        raise _err(src, f"{where}.preset", f"unknown preset {name!r}{hint}; valid presets: {', '.join(presets)}")
    return name


def _sub(src: str, where: str, base: dict, table) -> dict:
    """A preset sub-table with the scenario's keys on top (only the preset's keys are valid)."""
    return {**base, **_keys(src, where, table, tuple(base))}


def parse_sensing(sensors: dict | None, actuators: dict | None, src: str, control_dt_s: float) -> SensingConfig:
    """Validate the ``[sensors]`` and ``[actuators]`` tables of a scenario (either may be None: absent).

    Each table starts from its ``preset`` ("ideal" when absent) and every key given replaces the preset's, so one
    setting can be changed alone. The legacy ``[sensors] wrist_noise_n`` is ``[sensors.wrist_force]
    noise_std_n``. Delays must be whole multiples of ``control_dt_s`` [s]. Any problem raises
    :class:`~spacerobot_mj.core.scenario.ScenarioError` with the one-line message ``src: key: problem``.
    """
    return SensingConfig(
        sensors=_sensors(src, {} if sensors is None else sensors, control_dt_s),
        actuators=_actuators(src, {} if actuators is None else actuators, control_dt_s),
        source=src,
    )


def _sensors(src: str, sensors: dict, control_dt_s: float) -> SensorsConfig:
    """The ``[sensors]`` table over its preset."""
    s = _keys(src, "sensors", sensors, SENSOR_KEYS)
    p = PRESETS[_preset(src, "sensors", s, PRESETS)]
    wf = _sub(src, "sensors.wrist_force", p["wrist_force"], s.get("wrist_force", {}))
    if "wrist_noise_n" in s:
        if "noise_std_n" in s.get("wrist_force", {}):
            raise _err(src, "sensors.wrist_noise_n", "give either it or sensors.wrist_force.noise_std_n, not both")
        wf["noise_std_n"] = s["wrist_noise_n"]
        key_noise = "sensors.wrist_noise_n"
    else:
        key_noise = "sensors.wrist_force.noise_std_n"
    wt = _sub(src, "sensors.wrist_torque", p["wrist_torque"], s.get("wrist_torque", {}))
    jt = _sub(src, "sensors.joints", p["joints"], s.get("joints", {}))
    at = _sub(src, "sensors.attitude", p["attitude"], s.get("attitude", {}))
    k = "sensors.wrist_force."
    wrist_force = WristForceConfig(
        noise_std_n=_num(src, key_noise, wf["noise_std_n"], 0.0, 100.0),
        bias_n=_vec(src, k + "bias_n", wf["bias_n"], 2, "fx, fy in N", -1e3, 1e3),
        resolution_n=_num(src, k + "resolution_n", wf["resolution_n"], 0.0, 100.0),
        lowpass_hz=_num(src, k + "lowpass_hz", wf["lowpass_hz"], 0.0, 1e6),
    )
    k = "sensors.wrist_torque."
    wrist_torque = WristTorqueConfig(
        noise_std_nm=_num(src, k + "noise_std_nm", wt["noise_std_nm"], 0.0, 100.0),
        bias_nm=_num(src, k + "bias_nm", wt["bias_nm"], -1e3, 1e3),
        resolution_nm=_num(src, k + "resolution_nm", wt["resolution_nm"], 0.0, 100.0),
        lowpass_hz=_num(src, k + "lowpass_hz", wt["lowpass_hz"], 0.0, 1e6),
    )
    joints, attitude = _joints(src, jt), _attitude(src, at)
    return SensorsConfig(
        preset=s.get("preset", "ideal"),
        delay_s=_delay(src, "sensors.delay_s", s.get("delay_s", p["delay_s"]), control_dt_s),
        wrist_force=wrist_force,
        wrist_torque=wrist_torque,
        joints=joints,
        attitude=attitude,
    )


def _joints(src: str, jt: dict) -> JointsConfig:
    k = "sensors.joints."
    if jt["rate"] not in RATE_SOURCES:
        raise _err(src, k + "rate", f"must be one of {', '.join(RATE_SOURCES)}; got {jt['rate']!r}")
    return JointsConfig(
        noise_std_rad=_num(src, k + "noise_std_rad", jt["noise_std_rad"], 0.0, 1.0),
        resolution_rad=_num(src, k + "resolution_rad", jt["resolution_rad"], 0.0, 1.0),
        rate=jt["rate"],
        rate_noise_std_rad_s=_num(src, k + "rate_noise_std_rad_s", jt["rate_noise_std_rad_s"], 0.0, 10.0),
    )


def _attitude(src: str, at: dict) -> AttitudeConfig:
    k = "sensors.attitude."
    return AttitudeConfig(
        noise_std_rad=_num(src, k + "noise_std_rad", at["noise_std_rad"], 0.0, 1.0),
        rate_noise_std_rad_s=_num(src, k + "rate_noise_std_rad_s", at["rate_noise_std_rad_s"], 0.0, 10.0),
        rate_bias_rad_s=_num(src, k + "rate_bias_rad_s", at["rate_bias_rad_s"], -10.0, 10.0),
    )


def _actuators(src: str, actuators: dict, control_dt_s: float) -> ActuatorsConfig:
    """The ``[actuators]`` table over its preset."""
    a = _keys(src, "actuators", actuators, ACTUATOR_KEYS)
    pa = {**ACTUATOR_PRESETS[_preset(src, "actuators", a, ACTUATOR_PRESETS)], **a}
    lim = pa["torque_limit_nm"]
    if lim is not None:
        lim = _vec(src, "actuators.torque_limit_nm", lim, 4, "tau0..tau3 in N·m", 1e-9, 1e5)
    return ActuatorsConfig(
        preset=a.get("preset", "ideal"),
        torque_limit_nm=lim,
        bandwidth_hz=_num(src, "actuators.bandwidth_hz", pa["bandwidth_hz"], 0.0, 1e6),
        resolution_nm=_num(src, "actuators.resolution_nm", pa["resolution_nm"], 0.0, 100.0),
        delay_s=_delay(src, "actuators.delay_s", pa["delay_s"], control_dt_s),
    )


_IDEAL_SENSORS = parse_sensing(None, None, "<ideal>", 1.0).sensors


def _steps(delay_s: float, dt: float, what: str) -> int:
    k = delay_s / dt
    if abs(k - round(k)) > MULTIPLE_TOL * max(1.0, k):
        raise ValueError(f"{what} = {delay_s} s is not a multiple of the control period {dt} s")
    return round(k)


def _alpha(f_c: float, dt: float) -> float:
    """Gain of the discrete first-order low-pass y += alpha (x - y), alpha = dt / (dt + 1 / (2 pi f_c))."""
    return dt / (dt + 1.0 / (2.0 * math.pi * f_c))


def _runs(groups: list[tuple[int, int, float]]) -> list[tuple[slice, np.ndarray]]:
    """Column groups (start, stop, value) with value > 0, merged into contiguous runs with a per-column value:
    one vector operation per run in the step."""
    runs: list[tuple[int, int, list[float]]] = []
    for a, b, v in groups:
        if v > 0.0:
            if runs and runs[-1][1] == a:
                runs[-1] = (runs[-1][0], b, runs[-1][2] + [v] * (b - a))
            else:
                runs.append((a, b, [v] * (b - a)))
    return [(slice(a, b), np.array(v)) for a, b, v in runs]


# -- sensors -----------------------------------------------------------------------------------------------------
#: Columns of a step's row inside SensorSuite, ordered so that the quantised (theta1..fx, fy, mz) and the
#: filtered (fx, fy, mz) signals are contiguous, and each output is a slice.
QD, Q, TH0, JOINTS, RATE0, RATES, FORCE, TORQUE = (
    slice(0, 4), slice(4, 8), 4, slice(5, 8), 0, slice(1, 4), slice(8, 10), 10,
)  # fmt: skip


class SensorSuite:
    """What the controller receives, from the true signals of each control step.

    Per call of :meth:`sense`, in this order:

    1. **delay**: a ring buffer of ``delay_s / control_dt_s`` + 1 rows of true values; before enough history
       the oldest available, the initial value, is repeated. Delay first: the remaining stages are memoryless
       or linear time-invariant, so they commute with a pure delay, and :attr:`measured` is then the exact
       true value the sensed one is made from (log it: sensed - measured is the sensor error).
    2. **bias + noise**: the preset or scenario's offset plus white Gaussian noise, pre-drawn in blocks from one
       stream per sensor (:data:`STREAMS`).
    3. **low-pass**: first-order, per axis, state starting at the first sample (no start-up transient).
    4. **quantisation**: ``res * rint(x / res)``, after the noise, as an ADC sees the noisy analogue signal.
    5. **rates**: joint rates by "difference" of the sensed (quantised) angles over the control period (the first
       step, with no previous angle, passes the delayed true rate), or "gyro" (stages 1-2 on the true rate).

    theta0 takes the ``[sensors.attitude]`` model (star tracker, gyro), theta1..theta3 ``[sensors.joints]``.

    Args:
        config: the ``[sensors]`` table.
        seed: seed of the noise (the scenario's, or --seed).
        control_dt_s: control period [s]; ``config.delay_s`` must be a multiple of it.
        block: samples of noise pre-drawn per stream at a time (the noise does not depend on it).

    Attributes:
        measured: after a call, the delayed true row it was made from: [q_theta_dot (4), q_theta (4),
            wrist_force (2), wrist_torque] (a view, overwritten by the next call; copy it to keep it).
        ideal: the config is ideal: :meth:`sense` only copies its inputs.
        delay_steps: the delay in control steps.
    """

    def __init__(self, config: SensorsConfig, seed: int, control_dt_s: float, block: int = 1024):
        self.config = config
        self.seed = seed
        self.dt = control_dt_s
        self.delay_steps = _steps(config.delay_s, control_dt_s, "sensors.delay_s")
        self.ideal = config.ideal
        wf, wt, jt, at = config.wrist_force, config.wrist_torque, config.joints, config.attitude
        gyro = jt.rate == "gyro"
        # (stream index in STREAMS, columns, std, bias)
        self._noise = [
            (0, FORCE, wf.noise_std_n, wf.bias_n),
            (1, slice(TORQUE, TORQUE + 1), wt.noise_std_nm, (wt.bias_nm,)),
            (2, JOINTS, jt.noise_std_rad, (0.0, 0.0, 0.0)),
            (3, RATES, jt.rate_noise_std_rad_s if gyro else 0.0, (0.0, 0.0, 0.0)),
            (4, slice(TH0, TH0 + 1), at.noise_std_rad, (0.0,)),
            (5, slice(RATE0, RATE0 + 1), at.rate_noise_std_rad_s, (at.rate_bias_rad_s,)),
        ]
        self._bias = np.zeros(11)
        for _, cols, _, bias in self._noise:
            self._bias[cols] = bias
        self._block = block
        self._E = np.zeros((block, 11))  # bias + std z, one row per step
        lp = [(8, 10, wf.lowpass_hz), (10, 11, wt.lowpass_hz)]
        self._lowpass = [(ix, np.array([_alpha(f, control_dt_s) for f in fc]), np.zeros(fc.size))
                         for ix, fc in _runs(lp)]  # fmt: skip
        self._quant = _runs([(5, 8, jt.resolution_rad), (8, 10, wf.resolution_n), (10, 11, wt.resolution_nm)])
        self._difference = not gyro
        self._q_prev = np.zeros(3)
        self._ring = np.zeros((self.delay_steps + 1, 11))
        self.reset()

    def reset(self) -> None:
        """Back to the start: empty delay line and filters, every noise stream from its beginning."""
        children = np.random.SeedSequence(self.seed).spawn(len(STREAMS))
        self._rngs = [np.random.default_rng(ch) for ch in children]
        self._j = self._block  # refill at the first call
        self._n = 0
        self._ring[:] = 0.0
        self.measured = self._ring[0]

    def _refill(self) -> None:
        E = self._E
        E[:] = self._bias
        for stream, cols, std, bias in self._noise:
            if std > 0.0:
                E[:, cols] += std * self._rngs[stream].standard_normal((self._block, len(bias)))
        self._j = 0

    def sense(self, t: float, q_theta: np.ndarray, q_theta_dot: np.ndarray, wrist_force: np.ndarray,
              wrist_torque: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:  # fmt: skip
        """The sensed (q_theta [rad], q_theta_dot [rad/s], wrist_force [N], wrist_torque [N·m]) of this control
        step from the true ones at time ``t`` [s]; call once per control step, in order. The arrays returned are
        new (the suite keeps no reference to them)."""
        if self.ideal:
            return np.array(q_theta, dtype=float), np.array(q_theta_dot, dtype=float), \
                np.array(wrist_force, dtype=float), float(wrist_torque)  # fmt: skip
        ring, n = self._ring, self._n
        L = ring.shape[0]
        row = ring[n % L]
        row[QD] = q_theta_dot
        row[Q] = q_theta
        row[FORCE] = wrist_force
        row[TORQUE] = wrist_torque
        if n == 0:
            ring[:] = row.copy()  # history before t = 0: the initial value
        r = ring[(n + 1) % L]  # written delay_steps calls ago
        self.measured = r
        if self._j == self._block:
            self._refill()
        out = r + self._E[self._j]
        self._j += 1
        for ix, alpha, y in self._lowpass:
            if n == 0:
                y[:] = out[ix]
            else:
                y += alpha * (out[ix] - y)
            out[ix] = y
        for ix, res in self._quant:
            out[ix] = np.rint(out[ix] / res) * res
        if self._difference:
            if n > 0:
                out[RATES] = (out[JOINTS] - self._q_prev) / self.dt
            self._q_prev[:] = out[JOINTS]
        self._n = n + 1
        return out[Q], out[QD], out[FORCE], float(out[TORQUE])


# -- actuators ---------------------------------------------------------------------------------------------------
class ActuatorModel:
    """The torque that reaches the joints, from the controller's command, per control step.

    In this order: **delay** (ring buffer; before the first command arrives the drives apply zero), **clip** to
    the torque limit (the drive limits its current reference, so nothing downstream winds up; sets
    :attr:`limit_hit`), **first-order lag** of ``bandwidth_hz`` (state from zero), **quantisation** to
    ``resolution_nm``, and a final clip (a quantisation step may not leave the limit). "ideal" is the clip alone.

    Args:
        config: the ``[actuators]`` table.
        control_dt_s: control period [s]; ``config.delay_s`` must be a multiple of it.
        ctrl_lo, ctrl_hi: the model's actuator ctrlrange (4 each) [N·m]; ``torque_limit_nm`` may only narrow it.
        source: scenario file, for the error message.

    Raises:
        ScenarioError: ``torque_limit_nm`` exceeds the model's ctrlrange (it would silently have no effect).
    """

    def __init__(self, config: ActuatorsConfig, control_dt_s: float, ctrl_lo, ctrl_hi, source: str = ""):
        self.config = config
        self.dt = control_dt_s
        lo, hi = np.array(ctrl_lo, dtype=float), np.array(ctrl_hi, dtype=float)
        if config.torque_limit_nm is not None:
            lim = np.array(config.torque_limit_nm)
            if np.any(lim > hi) or np.any(-lim < lo):
                raise _err(source or "<scenario>", "actuators.torque_limit_nm",
                           f"{list(config.torque_limit_nm)} exceeds the model's ctrlrange "
                           f"[{', '.join(f'{a:g}..{b:g}' for a, b in zip(lo, hi))}] N·m")  # fmt: skip
            lo, hi = np.maximum(lo, -lim), np.minimum(hi, lim)
        self.lo, self.hi = lo, hi
        self.delay_steps = _steps(config.delay_s, control_dt_s, "actuators.delay_s")
        self.alpha = _alpha(config.bandwidth_hz, control_dt_s) if config.bandwidth_hz > 0 else 1.0
        self.ideal = self.delay_steps == 0 and config.bandwidth_hz == 0 and config.resolution_nm == 0
        self._ring = np.zeros((self.delay_steps + 1, lo.size))
        self._y = np.zeros(lo.size)
        self.reset()

    def reset(self) -> None:
        """Zero torque in the delay line and the lag."""
        self._ring[:] = 0.0
        self._y[:] = 0.0
        self._n = 0
        self.limit_hit = False

    def apply(self, tau_cmd: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The applied torque [N·m] for the command ``tau_cmd`` [N·m] of this step, written into ``out`` if given
        (e.g. a view of MjData.ctrl). :attr:`limit_hit` says whether the limit clipped it this step; it is also
        True for a non-finite command, which passes through as NaN (check it there, as the loop does today)."""
        if self.ideal:
            y = np.minimum(np.maximum(tau_cmd, self.lo), self.hi, out=out)
            self.limit_hit = bool((y != tau_cmd).any())
            return y
        ring, n = self._ring, self._n
        L = ring.shape[0]
        ring[n % L] = tau_cmd
        x = ring[(n + 1) % L]
        c = np.minimum(np.maximum(x, self.lo), self.hi)
        self.limit_hit = bool((c != x).any())
        y = self._y
        if self.alpha == 1.0:
            y[:] = c
        else:
            y += self.alpha * (c - y)
        r = self.config.resolution_nm
        v = np.rint(y / r) * r if r > 0 else y
        self._n = n + 1
        return np.minimum(np.maximum(v, self.lo), self.hi, out=out)
