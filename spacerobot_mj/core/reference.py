"""Desired trajectories and forces of a scenario as functions of time (Liu & Chen 2023, sec. 5).

Stage references are built once: a quintic (zero velocity and acceleration at both ends) from the
pose where the previous stage's reference ended (the robot's initial pose for stage 0), or the
stage's piecewise-linear points. F_yd is piecewise linear in time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..controllers.interface import Reference
from .scenario import Scenario, Stage

__all__ = ["StageReference", "ReferenceGenerator", "ReferenceTable"]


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

    def X_d(self, t):
        """(X_d, X_d_dot, X_d_ddot) at time t [s]: (4,) arrays for a scalar t, (m, 4) for m times."""
        scalar = np.ndim(t) == 0
        t = np.atleast_1d(np.asarray(t, dtype=float))
        s = self.stage
        if self.kind == "quintic":
            T = s.t_end - s.t_start
            tau = np.clip((t - s.t_start) / T, 0.0, 1.0)[:, None]
            p = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
            dp = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
            ddp = (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2
            d = self.end - self.start
            out = self.start + p * d, dp * d, ddp * d
        elif len(self.t_pts) == 1:
            out = np.repeat(self.x_pts[:1], t.size, axis=0), np.zeros((t.size, 4)), np.zeros((t.size, 4))
        else:
            i = np.clip(np.searchsorted(self.t_pts, t, side="right") - 1, 0, len(self.t_pts) - 2)
            v = (self.x_pts[i + 1] - self.x_pts[i]) / (self.t_pts[i + 1] - self.t_pts[i])[:, None]
            out = self.x_pts[i] + v * (t - self.t_pts[i])[:, None], v, np.zeros((t.size, 4))
        return tuple(a[0] for a in out) if scalar else out

    def F_yd(self, t):
        """Desired output force along the task axis [N] (a float for a scalar t, else an array)."""
        f = np.interp(t, self.f_t, self.f_v)
        return float(f) if np.ndim(t) == 0 else f


@dataclass(frozen=True)
class ReferenceTable:
    """The whole reference sampled at the control steps: one row per step (the reference is open-loop)."""

    t: np.ndarray
    stage: np.ndarray  # stage index per step [-]
    X_d: np.ndarray  # (n, 4)
    X_d_dot: np.ndarray
    X_d_ddot: np.ndarray
    F_yd: np.ndarray  # (n,) [N]

    def pose_rows(self) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
        """X_d, X_d_dot, X_d_ddot as lists of per-step row views (cheaper to index in the loop)."""
        return list(self.X_d), list(self.X_d_dot), list(self.X_d_ddot)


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
            sr = StageReference(
                s, i, s.X_d.kind, start, end, t_pts, x_pts, f[:, 0], f[:, 1], np.array(s.axis, dtype=float)
            )
            self.stages.append(sr)
            prev_end = sr.X_d(s.t_end)[0]

    def stage_reference(self, i: int) -> Reference:
        """A new :class:`Reference` with stage ``i``'s constant fields (X_d and F_yd still zero)."""
        s = self.stages[i].stage
        return Reference(X_d=np.zeros(4), X_d_dot=np.zeros(4), X_d_ddot=np.zeros(4), F_yd=0.0, axis=self.stages[i].axis,
                         impedance=s.impedance, holding=s.holding, stage_index=i, tracked=s.tracked,
                         stage=s.name)  # fmt: skip

    def table(self, t: np.ndarray) -> ReferenceTable:
        """The reference at the (increasing) times ``t`` [s], vectorised."""
        t = np.asarray(t, dtype=float)
        ends = np.array([s.t_end for s in self.scenario.stages[:-1]])
        # The stage holding t: the first whose t_end is after it (stages are contiguous; the last takes the rest).
        stage = np.searchsorted(ends, t, side="right")
        X = np.zeros((3, t.size, 4))
        F = np.zeros(t.size)
        for i, sr in enumerate(self.stages):
            rows = stage == i
            if rows.any():
                X[:, rows] = sr.X_d(t[rows])
                F[rows] = sr.F_yd(t[rows])
        X_d, X_d_dot, X_d_ddot = (np.ascontiguousarray(x) for x in X)
        return ReferenceTable(t, stage, X_d, X_d_dot, X_d_ddot, F)
