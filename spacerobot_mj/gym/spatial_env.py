"""The spatial robot as a Gymnasium environment: one spatial run (:class:`~spacerobot_mj.core.spatial_run.
SpatialEpisode`), one control step per step (docs/gym.md, "The spatial robot").

``gymnasium.make("spacerobot_mj/Insertion-v0", scenario="spatial_insertion_constant_friction")`` builds it (the
registered ids take any scenario; :func:`~spacerobot_mj.gym.env.make_env` picks this class for a spatial one).

- Action (Box [-1, 1]^9): ``residual`` (default), torques added to the base controller's, a * residual_scale *
  the actuators' limits (a = 0 is the base controller's own law: a zero-action episode is ``run_spatial``, metrics
  bit for bit); or ``torque``, the nine torques a * limits (the base controller still runs, for its state).
- Observation (Box, 37): t [s]; the sensed carrier quaternion (w, x, y, z) and body rates [rad/s]; q_arm [rad],
  qd_arm [rad/s]; wrist force [N] and torque [N·m] (wrist frame); the reference p_d [m] and v_d [m/s] (carrier
  frame), the plug axis of R_d (3), F_yd [N], the stage index.
- Reward: -dt (|e_p|² + |e_R|² + |e_0|²) / (1e-3)² per step, the spec's errors of the step (the tracked point against
  the testbed's X_c, its orientation and the carrier's attitude on SO(3), from the ground truth: the environment is
  the testbed), + ``success_bonus`` at a successful end, - ``failure_penalty`` when the run stops early.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from ..core.scenario import Scenario, load_scenario
from ..core.spatial_run import SpatialEpisode
from ..sim.spatial_recorder import rotation_log
from .seeding import episode_seed

__all__ = ["SPATIAL_ACTION_MODES", "SpatialRobotEnv"]

SPATIAL_ACTION_MODES = ("residual", "torque")
SPEC_M = 1e-3  # [m, rad] the error scale of the reward: the paper's accuracy
_OBS = 37


class SpatialRobotEnv(gymnasium.Env):
    """A spatial scenario as a Gymnasium environment (module docstring)."""

    metadata = {"render_modes": [], "render_fps": 1000}

    def __init__(self, scenario: Scenario | str | Path = "spatial_insertion_constant_friction", controller: Any = None,
                 options: Mapping[str, Any] | None = None, action_mode: str = "residual",
                 residual_scale: float = 0.1, success_bonus: float = 1.0, failure_penalty: float = 1.0,
                 render_mode: str | None = None) -> None:  # fmt: skip
        if action_mode not in SPATIAL_ACTION_MODES:
            raise ValueError(f"action_mode {action_mode!r}; the spatial robot's: {', '.join(SPATIAL_ACTION_MODES)}")
        if render_mode is not None:
            raise ValueError("the spatial environment does not render yet (docs/spatial_model.md)")
        if not 0.0 < residual_scale <= 1.0:
            raise ValueError(f"residual_scale must be in (0, 1], got {residual_scale!r}")
        self.scenario = sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        if not sc.spatial:
            raise ValueError(f"{sc.source}: not a spatial scenario (model = {sc.model!r}); use SpaceRobotEnv")
        self.action_mode, self.render_mode = action_mode, render_mode
        self._controller, self._options = controller, dict(options or {})
        self._scale, self._bonus, self._penalty = float(residual_scale), float(success_bonus), float(failure_penalty)
        self.observation_space = spaces.Box(-np.inf, np.inf, (_OBS,), dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (9,), dtype=np.float64)
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / sc.control_dt_s))}
        self._episode: SpatialEpisode | None = None
        self._first_reset = True

    @property
    def episode(self) -> SpatialEpisode | None:
        """The current run (``episode.result`` once it ended)."""
        return self._episode

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        run_seed = episode_seed(self, seed)
        ep = SpatialEpisode(self.scenario, self._controller, run_seed, self._options or None)
        self._episode = ep
        self._compute = ep.controller.controller.compute
        self._tau_max = ep.plant.ctrl_hi
        return self._observation(), self._info(None)

    def step(self, action):
        ep = self._episode
        if ep is None or ep.result is not None:
            raise RuntimeError("step() before reset() or after the episode ended; call reset()")
        a = np.clip(np.asarray(action, dtype=np.float64).reshape(9), -1.0, 1.0)
        compute = self._compute
        if self.action_mode == "torque":
            tau = a * self._tau_max

            def law(obs, ref):
                compute(obs, ref)
                return tau
        elif a.any():
            r = a * self._scale * self._tau_max

            def law(obs, ref):
                return compute(obs, ref) + r
        else:
            law = compute
        going = ep.step(law)
        reward = -self.scenario.control_dt_s * self._errors2()
        res = ep.result
        terminated = truncated = False
        if not going and res is not None:
            if res.status != "ok":
                terminated, reward = True, reward - self._penalty
            elif res.metrics["success"]:
                terminated, reward = True, reward + self._bonus
            else:
                truncated = True
        return self._observation(), float(reward), terminated, truncated, self._info(res)

    def _errors2(self) -> float:
        """|e_p|² + |e_R|² + |e_0|² of the step just run, over (1e-3)² (ground truth, the testbed's X_c)."""
        ep = self._episode
        assert ep is not None
        ref = ep.ref
        R0, p, R = ep.plant.truth_pose(ref.tracked)
        e_p = p - (ref.p_d + ref.axis * ep.s[0])
        e_R = rotation_log((R @ ref.R_d.T)[None])[0]
        e_0 = rotation_log((ref.R0_d.T @ R0)[None])[0]
        return float(e_p @ e_p + e_R @ e_R + e_0 @ e_0) / SPEC_M**2

    def _observation(self) -> np.ndarray:
        ep = self._episode
        assert ep is not None
        o, r = ep.obs, ep.ref
        return np.concatenate([[o.t], o.carrier_quat, o.carrier_rate, o.q_arm, o.qd_arm, o.wrist_force,
                               o.wrist_torque, r.p_d, r.v_d, r.R_d[:, 1], [r.F_yd, r.stage_index]])  # fmt: skip

    def _info(self, res: Any) -> dict[str, Any]:
        ep = self._episode
        assert ep is not None
        info: dict[str, Any] = {"t": float(ep.obs.t), "stage": ep.ref.stage, "stage_index": int(ep.ref.stage_index),
                                "success": False, "status": "running"}  # fmt: skip
        if res is not None:
            info.update(success=bool(res.metrics["success"]), status=res.status, metrics=res.metrics)
        return info
