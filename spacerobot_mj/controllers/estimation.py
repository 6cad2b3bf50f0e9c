"""A sensor pre-stage in front of a controller's law: rates, the lateral wrist wrench, delay (docs/controllers.md).

Numpy only (no MuJoCo); it reads nothing but the observations and its own options. What it does, and why
(measured on 5.1 with ``[sensors] preset = "realistic"``, docs/sensing.md):

- **Rates from quantised angles.** A joint without a tachometer differences its encoder: a 20-bit encoder
  differenced at 1 kHz moves in steps of 6e-3 rad/s, and fed to the default controller's K_D and adaptive
  network that noise costs ~6e-4 m in contact. Where the sensed rate *is* the backward difference of the
  sensed angle (checked on every step, per channel: bit for bit on ``EVIDENCE_STEPS`` steps in a row, the angle
  moving on at least one of them), the stage uses the rate of a critically damped second-order observer of the
  angle of bandwidth w = 2 pi ``rate_observer_hz``: q_hat' = v_hat + 2 w (q - q_hat), v_hat' = w² (q - q_hat),
  explicit Euler at the control period. It tracks a ramp with no steady error; v_hat is the rate through
  w² / (s + w)². Rates from a rate sensor (a gyro, or ideal true rates) never match and pass unchanged.
- **The plug's inertia in the wrist feedforward.** The default controller feeds the wrist wrench forward; in
  free space that reading is the plug's own inertial wrench, so the plug's inertia is counted twice (up to 79 %
  of the task inertia in one lateral/rotational direction at the 5.1 pose). Without lag that only raises the
  loop gain; with 1 ms of sensor delay and a 500 Hz anti-aliasing filter it is delayed positive acceleration
  feedback: a 26 Hz oscillation of x and theta_Bt (1.3e-3 m, 3.2e-3 rad). The stage does not filter it away;
  :class:`EstimatedController` switches on, once the input has shown real sensors (a differenced rate, as
  above), options of the inner controller given as ``engage``: for ``nominal_rbf`` its
  ``delay_compensation``, which subtracts the plug's inertial wrench (believed plug, velocity from the
  observer's rates differenced over one step) from the reading, leaving the contact wrench.
- **The lateral wrist wrench** (an option, off by default): ``lateral = "on"`` (or "auto": once real sensors
  are seen) low-passes the wrist-frame fx and torque mz at ``lateral_lowpass_hz``; the axial fy passes. It
  also stops the 26 Hz mode, but delays the lateral contact wrench (the plug leaving the hole in 5.3:
  1.8e-3 rad).
- **Delay.** With ``delay_s`` (the age of the readings, a property of the robot's own sensors that a user
  sets; default 0 = off) the angles are predicted forward, q + delay_s q_dot.

With ideal sensors and the default options the stage is an exact pass-through (the same floats) and engages
nothing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from .interface import Observation, Reference

__all__ = ["SensorEstimator", "EstimatedController", "RATE_MODES", "LATERAL_MODES", "EVIDENCE_STEPS"]

RATE_MODES = ("auto", "observer", "sensed")
EVIDENCE_STEPS = 10  # consecutive steps of rate == difference (with motion) that mark a channel differenced
LATERAL_MODES = ("auto", "on", "off")

#: Steps with motion after which, with no evidence of real sensors, the readings are taken to be ideal for the
#: rest of the run (a robot's sensors do not change mid-run; the stage then costs nothing): 0.2 s at 1 kHz.
DECIDE_MOVING_STEPS = 200


@dataclass
class SensorEstimator:
    """The pre-stage: :meth:`estimate` turns a sensed observation into the one the law uses.

    Attributes:
        rates: "auto" (the observer's rate on each channel once its sensed rate was the backward difference of
            its sensed angle), "observer" (on every channel) or "sensed" (pass the sensed rates).
        rate_observer_hz: bandwidth w / 2 pi of the angle observer [Hz].
        lateral: "off", "on" or "auto" (low-pass fx and mz once a differenced rate was seen).
        lateral_lowpass_hz: first-order cut-off for the wrist-frame fx and torque mz [Hz].
        delay_s: known age of the readings [s]; the angles are predicted forward by it (0 = off).
        dt: control period [s]; set by :meth:`reset`.
    """

    rates: str = "auto"
    rate_observer_hz: float = 100.0
    lateral: str = "off"
    lateral_lowpass_hz: float = 2.0
    delay_s: float = 0.0
    dt: float | None = None

    def __post_init__(self) -> None:
        for k, valid in (("rates", RATE_MODES), ("lateral", LATERAL_MODES)):
            if getattr(self, k) not in valid:
                raise ValueError(f"{k}: unknown mode {getattr(self, k)!r}; valid: {', '.join(valid)}")
        for k in ("rate_observer_hz", "lateral_lowpass_hz", "delay_s"):
            v = getattr(self, k)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0.0:
                raise ValueError(f"{k}: expected a finite number >= 0, got {v!r}")
            setattr(self, k, float(v))
        self.differenced = np.zeros(4, dtype=bool)  # channels whose sensed rate was seen to be a difference
        self._x = np.zeros((3, 4))  # q_hat, v_hat, q_prev
        self._streak = np.zeros(4, dtype=int)  # consecutive steps of rate == difference
        self._moved = np.zeros(4, dtype=bool)  # the angle moved during the streak
        self._w = np.zeros(2)  # the lateral low-pass: fx, mz
        self._obs = Observation(t=0.0, q_theta=np.zeros(4), q_theta_dot=np.zeros(4), wrist_force=np.zeros(2))
        self._n = 0
        self._moving = 0  # steps on which some angle moved
        self.passthrough = False  # decided: the readings are ideal, the stage passes them on untouched

    @property
    def observed(self) -> np.ndarray:
        """The channels whose rate the observer gives."""
        if self.rates == "observer":
            return np.ones(4, dtype=bool)
        return self.differenced if self.rates == "auto" else np.zeros(4, dtype=bool)

    def _ideal_unless_evidence(self) -> bool:
        """Every setting leaves ideal readings untouched unless evidence of real sensors turns something on."""
        return self.rates == "auto" and self.lateral in ("off", "auto") and self.delay_s == 0.0

    @property
    def real_sensors(self) -> bool:
        """The input has shown real sensors (a channel's rate was the difference of its angle)."""
        return bool(self.differenced.any())

    @property
    def lateral_filtered(self) -> bool:
        """Whether fx and mz are low-passed."""
        return self.lateral == "on" or (self.lateral == "auto" and self.real_sensors)

    def reset(self, dt: float | None = None) -> None:
        """Forget the state (the evidence too); ``dt`` the control period [s]."""
        if dt is not None:
            self.dt = float(dt)
        self.differenced[:] = False
        self._streak[:] = 0
        self._moved[:] = False
        self._n = 0
        self._moving = 0
        self.passthrough = False

    def estimate(self, obs: Observation) -> Observation:
        """The observation the law sees (the stage's own buffer, valid until the next call)."""
        if self.passthrough:
            return obs
        if self.dt is None:
            raise RuntimeError("SensorEstimator: reset(dt) was not called before estimate")
        dt, out = self.dt, self._obs
        q = np.asarray(obs.q_theta, dtype=float)
        qd = np.asarray(obs.q_theta_dot, dtype=float)
        fx, mz = float(obs.wrist_force[0]), float(obs.wrist_torque)
        q_hat, v_hat, q_prev = self._x
        if self._n == 0:
            q_hat[:], v_hat[:] = q, qd
            self._w[:] = fx, mz
        else:
            # Evidence, per channel: the rate is bit for bit the backward difference of the angle, step after step,
            # and the angle moved (a resting robot's zero rate is no evidence; nor is one coincidence).
            same = qd == (q - q_prev) / dt
            self._streak = np.where(same, self._streak + 1, 0)
            self._moved = same & (self._moved | (q != q_prev))
            self.differenced |= (self._streak >= EVIDENCE_STEPS) & self._moved
            self._moving += bool((q != q_prev).any())
            w = 2.0 * math.pi * self.rate_observer_hz
            r = q - q_hat
            q_hat += dt * (v_hat + 2.0 * w * r)
            v_hat += dt * (w * w) * r
            a = dt / (dt + 1.0 / (2.0 * math.pi * self.lateral_lowpass_hz)) if self.lateral_lowpass_hz > 0 else 1.0
            self._w[0] += a * (fx - self._w[0])
            self._w[1] += a * (mz - self._w[1])
        q_prev[:] = q
        self._n += 1
        if self._moving >= DECIDE_MOVING_STEPS and self._ideal_unless_evidence() and not self.differenced.any():
            self.passthrough = True  # the robot has moved long enough with no sign of real sensors: it never will
        out.t = obs.t
        out.q_theta[:] = q
        out.q_theta_dot[:] = qd
        out.wrist_force[:] = obs.wrist_force
        out.wrist_torque = mz
        use = self.observed
        if use.any():
            out.q_theta_dot[use] = v_hat[use]
        if self.delay_s > 0.0:
            out.q_theta += self.delay_s * out.q_theta_dot
        if self.lateral_filtered:
            out.wrist_force[0] = self._w[0]
            out.wrist_torque = float(self._w[1])
        return out


class EstimatedController:
    """A controller behind a :class:`SensorEstimator`: compute(obs, ref) = inner.compute(estimate(obs), ref).

    ``engage``: attributes of the inner controller set (``setattr``, then its ``options_changed()`` if it has one)
    from the step on which the estimator has seen real sensors (:attr:`SensorEstimator.real_sensors`) and restored
    by ``reset`` (which repacks them); with ideal sensors they are never set. ``reset`` and ``state`` reach the
    inner controller (its state plus ``rate_observed``, the channels whose rate the observer gives,
    ``lateral_filtered`` and ``engaged``, 0/1); any other attribute is the inner controller's.
    """

    def __init__(self, inner: Any, estimator: SensorEstimator, engage: dict[str, Any] | None = None,
                 name: str | None = None) -> None:  # fmt: skip
        self.inner = inner
        self.estimator = estimator
        self.engage = dict(engage or {})
        self._saved = {k: getattr(inner, k) for k in self.engage}
        self.engaged = False
        self.name = name or getattr(inner, "name", type(inner).__name__)
        self._rate_observed = np.zeros(4)  # state()'s rate_observed: one buffer, rewritten in place

    def reset(self, belief: Any = None, dt: float | None = None) -> None:
        for k, v in self._saved.items():
            setattr(self.inner, k, v)
        self.engaged = False
        self.inner.reset(belief, dt)
        self.estimator.reset(dt if dt is not None else getattr(self.inner, "dt", None))

    def compute(self, obs: Observation, ref: Reference) -> np.ndarray:
        if self.estimator.passthrough:  # decided: ideal readings, nothing to estimate or engage
            return self.inner.compute(obs, ref)
        est = self.estimator.estimate(obs)
        if self.engage and not self.engaged and not self.estimator.passthrough and self.estimator.real_sensors:
            for k, v in self.engage.items():
                setattr(self.inner, k, v)
            if hasattr(self.inner, "options_changed"):  # options that live in a compiled record are repacked
                self.inner.options_changed()
            self.engaged = True
        return self.inner.compute(est, ref)

    def state(self) -> dict[str, Any]:
        out = self.inner.state() if hasattr(self.inner, "state") else {}
        e = self.estimator
        if not e.passthrough:  # a pass-through stage observes no channel: the buffer holds the zeros of its last step
            self._rate_observed[:] = e.observed
        out["rate_observed"] = self._rate_observed
        out["lateral_filtered"] = 0.0 if e.passthrough else float(e.lateral_filtered)
        out["engaged"] = float(self.engaged)
        return out

    def __getattr__(self, name: str) -> Any:
        if name in ("inner", "estimator", "engage", "_saved", "engaged"):  # not set yet (unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.inner, name)
