"""The testbed's own compliant reference X_c, against which the spec is judged (docs/metrics.md).

A controller that grades itself cannot fail: the spec (Liu & Chen 2023, sec. 1: 1e-3 rad, 1e-3 m) compares the
pose with a compliant reference, and a controller that reported its own pose as X_c would always meet it. So the
run integrates the impedance law itself (Liu & Chen 2023, eq. 6-7, :mod:`spacerobot_mj.model.impedance`), per
row, from

- the gains the controller declares: ``M_Bt``, ``B_Bt``, ``K_Bt`` (and the project's ``force_integral``,
  ``integral_leak``) in its ``state()`` every step, or once in what its ``reset()`` returns; none declared: the
  reference is X_d (a rigid controller is judged on X_d);
- the scenario's stages: impedance ``off`` (X_c = X_d), ``virtual`` (F_ref = 0) or ``measured`` (F_ref = the
  sensed wrist force along n); the state restarts where the mode changes, as the bundled controllers' does;
- the wrist force the controller was given (what the robot senses), rotated by the sensed joint angles, with
  the robot's believed kinematics;
- for the integral's stuck test (|F| > STUCK_FORCE_N while the tracked point moves slower than
  STUCK_SPEED_M_S along n), the speed the point really had (the true joint rates, the believed kinematics):
  whether the plug is stuck is a fact of the run, and a rate differenced from a quantised encoder reads zero
  on rows where a sliding plug moves (with the realistic preset, 132 rows of 5.1 called stuck, 2 mm of X_c).
  With ideal sensors true and sensed rates are the same floats.

X_c = X_d + n s. The bundled controllers declare their gains and integrate the same law on the same inputs, so
their X_c is the testbed's to round-off (tests/test_verdicts.py); a controller's own X_c is recorded beside
(``controller.X_c``) and metrics.json says how far it is from the testbed's.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..controllers.base import IMPEDANCE_MODES, STUCK_FORCE_N, STUCK_SPEED_M_S
from ..model.impedance import admittance_rows, sensed_inputs_rows
from ..model.kinematics import chain_lengths
from .trajectory import CONTROLLER_PREFIX, Trajectory

__all__ = ["GAIN_KEYS", "CompliantReference"]

#: the gains a controller declares, and the value of each it may leave out (the law's extension off)
GAIN_KEYS = {"M_Bt": None, "B_Bt": None, "K_Bt": None, "force_integral": 0.0, "integral_leak": 0.0}
_REQUIRED = ("M_Bt", "B_Bt", "K_Bt")


class CompliantReference:
    """The testbed's X_c of one run, written per block into the trajectory's ``X_c`` channel."""

    def __init__(self, traj: Trajectory, scenario: Any, belief: Any, dt: float):
        self.traj, self.dt = traj, float(dt)
        stages = scenario.stages
        self._mode = np.array([IMPEDANCE_MODES.index(s.impedance) for s in stages])
        self._axes = np.array([s.axis for s in stages], dtype=float)
        self._L = np.array([chain_lengths(belief.for_task(s.holding, s.tracked)) for s in stages])
        self._x = np.zeros(4)  # the law's state, carried from block to block
        self._prev_mode = 0  # "off": the controllers' mode before the first step
        self.declared: dict[str, float] | None = None  # gains declared once, by reset()

    def declare(self, gains: Any) -> None:
        """Gains a controller declared once (what its ``reset()`` returned, if a mapping with M_Bt, B_Bt, K_Bt)."""
        if isinstance(gains, Mapping) and all(k in gains for k in _REQUIRED):
            self.declared = {k: float(gains.get(k, d if d is not None else 0.0)) for k, d in GAIN_KEYS.items()}

    def gains(self, rows: slice, n: int) -> np.ndarray | None:
        """The declared gains of the rows, (n, 5) in :data:`GAIN_KEYS` order; None if the controller declares none."""
        T = self.traj
        if all(CONTROLLER_PREFIX + k in T for k in _REQUIRED):
            cols = []
            for k, default in GAIN_KEYS.items():
                name = CONTROLLER_PREFIX + k
                cols.append(T.buffer(name)[rows] if name in T else np.full(n, default))
            return np.column_stack(cols).astype(float)
        if self.declared is not None:
            return np.tile([self.declared[k] for k in GAIN_KEYS], (n, 1))
        return None

    def flush(self, k0: int, k1: int) -> None:
        """X_c of rows [k0, k1) (their reference, sensed and controller channels already written)."""
        T, rows, n = self.traj, slice(k0, k1), k1 - k0
        stage = T.buffer("stage")[rows].astype(int)
        X_d = T.buffer("X_d")[rows]
        gains = self.gains(rows, n)
        if gains is None:
            T.buffer("X_c")[rows] = X_d
            return
        axes, mode = self._axes[stage], self._mode[stage]
        F = np.empty(n)
        speed = np.empty(n)
        L = np.ascontiguousarray(self._L[stage])
        fw = np.ascontiguousarray(T.buffer("sensed.wrist_force")[rows])
        q, qd, q_true, qd_true = (np.ascontiguousarray(T.buffer(name)[rows]) for name in (
            "sensed.q_theta", "sensed.q_theta_dot", "true.q_theta", "true.q_theta_dot"))  # fmt: skip
        sensed_inputs_rows(L, q, qd, fw, axes, F, speed)  # the force as the controller was given it
        sensed_inputs_rows(L, q_true, qd_true, fw, axes, np.empty(n), speed)  # the speed it had: is the plug stuck?
        stuck = (np.abs(F) > STUCK_FORCE_N) & (np.abs(speed) < STUCK_SPEED_M_S)
        e_F = T.buffer("F_yd")[rows] - np.where(mode == 2, F, 0.0)
        prev = np.concatenate([[self._prev_mode], mode[:-1]])
        s = np.empty(n)
        admittance_rows(self._x, self.dt, np.ascontiguousarray(gains), e_F, stuck, mode != 0, mode != prev, s)
        self._prev_mode = int(mode[-1])
        T.buffer("X_c")[rows] = X_d + axes * s[:, None]
