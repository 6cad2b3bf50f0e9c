"""Desired trajectories and forces of a scenario as functions of time (Liu & Chen 2023, sec. 5).

Stage references are built once: a quintic (zero velocity and acceleration at both ends) from the
pose where the previous stage's reference ended (the robot's initial pose for stage 0), or the
stage's piecewise-linear points. F_yd is piecewise linear in time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controllers.base import Reference
from .scenario import Scenario, Stage

__all__ = ["StageReference", "ReferenceGenerator"]


@dataclass(frozen=True)
class StageReference:
    """One stage's X_d(t) and F_yd(t), ready to evaluate."""

    stage: Stage
    index: int
    kind: str
    start: np.ndarray  # quintic start pose
    end: np.ndarray  # quintic end pose
    t_pts: np.ndarray  # points: times [s]
    x_pts: np.ndarray  # points: poses (k x 4)
    f_t: np.ndarray
    f_v: np.ndarray
    axis: np.ndarray

    def X_d(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(X_d, X_d_dot, X_d_ddot) at time t [s]."""
        s = self.stage
        if self.kind == "quintic":
            T = s.t_end - s.t_start
            tau = min(max((t - s.t_start) / T, 0.0), 1.0)
            p = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            dp = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
            ddp = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
            d = self.end - self.start
            return self.start + p * d, dp * d, ddp * d
        if len(self.t_pts) == 1:
            return self.x_pts[0].copy(), np.zeros(4), np.zeros(4)
        i = min(max(int(np.searchsorted(self.t_pts, t, side="right")) - 1, 0), len(self.t_pts) - 2)
        dt = self.t_pts[i + 1] - self.t_pts[i]
        v = (self.x_pts[i + 1] - self.x_pts[i]) / dt
        return self.x_pts[i] + v * (t - self.t_pts[i]), v, np.zeros(4)

    def F_yd(self, t: float) -> float:
        """Desired output force along the task axis [N]."""
        return float(np.interp(t, self.f_t, self.f_v))


class ReferenceGenerator:
    """All stages of a scenario; ``X_start`` is the tracked point's pose at t = 0."""

    def __init__(self, scenario: Scenario, X_start: np.ndarray):
        self.scenario = scenario
        self.stages: list[StageReference] = []
        prev_end = np.asarray(X_start, dtype=float)
        for i, s in enumerate(scenario.stages):
            if s.X_d.kind == "quintic":
                start, end = prev_end.copy(), np.array(s.X_d.to)
                t_pts = x_pts = np.zeros(0)
            else:
                pts = np.array(s.X_d.points)
                t_pts, x_pts = pts[:, 0], pts[:, 1:]
                start = end = np.zeros(4)
            f = np.array(s.F_yd)
            sr = StageReference(s, i, s.X_d.kind, start, end, t_pts, x_pts, f[:, 0], f[:, 1], np.array(s.axis))
            self.stages.append(sr)
            prev_end = sr.X_d(s.t_end)[0]
        self._i = 0

    def __call__(self, t: float) -> Reference:
        i = self._i = self.scenario.stage_at(t, self._i)
        sr = self.stages[i]
        X_d, X_d_dot, X_d_ddot = sr.X_d(t)
        s = sr.stage
        return Reference(
            X_d=X_d,
            X_d_dot=X_d_dot,
            X_d_ddot=X_d_ddot,
            F_yd=sr.F_yd(t),
            axis=sr.axis,
            impedance=s.impedance,
            holding=s.holding,
            stage_index=i,
            tracked=s.tracked,
        )
