"""The Gymnasium environment: one scenario run (:class:`spacerobot_mj.core.loop.Episode`), one control step per step.

The environment steps the loop the CLI runs (observe -> compute -> actuate -> step -> record): each ``step``
gives that control step a torque law built from the action (:mod:`spacerobot_mj.gym.spaces`), around the base
controller. A zero action in ``residual`` (the default) or ``impedance`` mode is the base controller's own law, so
a zero-action episode is ``spacerobot_mj.run(scenario)``, metrics bit for bit.

Episode: ``reset`` builds the run (the plant, the base controller, the reference, the recorder) and returns the
observation of step 0; each ``step`` integrates ``action_repeat`` (1) control periods with the action held; the last
one also records the final row (with the same action: no integration follows it), so an episode of duration T at
control period dt has ceil(T / dt / action_repeat) steps.
It ends with the run: ``terminated`` on success (at the duration) or failure (the loop's own statuses: ``force_limit``
beyond the force limit, ``diverged``, ``controller_error``), ``truncated`` at the duration without success.
``info``: ``t`` [s], ``stage``, ``stage_index``, ``success`` (False until the end), ``status``; at the end also
``metrics``, the run's metrics.json dictionary.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, cast

import gymnasium
import numpy as np
from gymnasium import spaces

from ..core.loop import Episode, build_controller
from ..core.scenario import Scenario, load_scenario, with_overrides
from .reward import RewardConfig, TruthProbe
from .seeding import episode_seed
from .spaces import ACTION_MODES, observation_bounds

__all__ = ["SpaceRobotEnv", "make_env", "with_sensors"]


def _live_view() -> Any:
    """The live view of ``render_mode="human"``: 127.0.0.1:8765, or a free port if that one is taken; its URL on
    stderr."""
    import sys

    from ..output.live import DEFAULT_PORT, LiveError, LiveView
    from ..resources import layout_path

    try:
        view = LiveView(port=DEFAULT_PORT)
    except LiveError:
        view = LiveView(port=0)
    print(f"spacerobot_mj: live view of the episodes at {view.url} (Foxglove or Lichtblick: open a Foxglove "
          f"WebSocket connection; layout {layout_path(camera=False)})", file=sys.stderr)  # fmt: skip
    return view


def with_sensors(scenario: Scenario | str | Path, sensors: Mapping[str, Any] | None = None) -> Scenario:
    """A scenario (a name, a path or a :class:`Scenario`) with its ``[sensors]`` table replaced by ``sensors``,
    validated as the file would be (an unknown key is a ScenarioError)."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    return sc if sensors is None else with_overrides(sc, {"sensors": dict(sensors)})


def make_env(scenario: Scenario | str | Path = "insertion_constant_friction", **kwargs: Any) -> gymnasium.Env:
    """The registered ids' entry point: :class:`SpaceRobotEnv`, or for a spatial scenario (``model =
    "spatial_robot"``) :class:`~spacerobot_mj.gym.spatial_env.SpatialRobotEnv` with the same keyword arguments."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if sc.spatial:
        from .spatial_env import SpatialRobotEnv

        return SpatialRobotEnv(sc, **kwargs)
    return SpaceRobotEnv(scenario, **kwargs)


class SpaceRobotEnv(gymnasium.Env):
    """A scenario of spacerobot-mj as a Gymnasium environment (module docstring; docs/gym.md).

    Args:
        scenario: a bundled scenario name, a path to a scenario file, or a :class:`Scenario`.
        controller: the base controller (a name, ``file.py:Name``, ``package.module:Name`` or an object);
            default the scenario's (a file or module the scenario names runs only with ``allow_code``).
        options: the base controller's options (as ``--set``; over the scenario's ``[control] options``).
        action_mode: "residual" (default), "torque" or "impedance" (:mod:`spacerobot_mj.gym.spaces`).
        sensors: a ``[sensors]`` table replacing the scenario's (e.g. ``{"wrist_noise_n": 0.1}`` [N]).
        reward: a :class:`RewardConfig` or a table of its weights.
        residual_scale: residual torque at a = 1 as a fraction of each joint's limit [-].
        gain_range: impedance gain factor at a = ±1 (K_Bt, B_Bt times gain_range**a) [-].
        action_repeat: control steps per env step, the action held and the rewards summed [-] (1: one step is
            one control period; more amortise a vector env's inter-process traffic).
        render_mode: None, "rgb_array" (640x480 frames of the "tracking" camera, offscreen on the CPU) or "human":
            each episode streamed live, at real time, to a Foxglove WebSocket server on 127.0.0.1 (port 8765, or a
            free one if that is taken; its URL printed on stderr and in ``live_view.url``) that Foxglove and
            Lichtblick open (headless machines have no window; docs/live.md).
        camera: the MJCF camera to render.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 1000}  # per instance: one frame per env step

    def __init__(self, scenario: Scenario | str | Path = "insertion_constant_friction", controller: Any = None,
                 options: Mapping[str, Any] | None = None, action_mode: str = "residual",
                 sensors: Mapping[str, Any] | None = None, reward: RewardConfig | Mapping[str, float] | None = None,
                 residual_scale: float = 0.1, gain_range: float = 4.0, action_repeat: int = 1,
                 render_mode: str | None = None, camera: str = "tracking", allow_code: bool = False):  # fmt: skip
        if action_mode not in ACTION_MODES:
            raise ValueError(f"action_mode {action_mode!r}; valid: {', '.join(ACTION_MODES)}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode {render_mode!r}; valid: None, {', '.join(self.metadata['render_modes'])}")
        if not 0.0 < residual_scale <= 1.0:
            raise ValueError(f"residual_scale must be in (0, 1], got {residual_scale!r}")
        if not gain_range > 1.0:
            raise ValueError(f"gain_range must be > 1, got {gain_range!r}")
        if isinstance(action_repeat, bool) or not isinstance(action_repeat, int) or action_repeat < 1:
            raise ValueError(f"action_repeat must be an integer >= 1, got {action_repeat!r}")
        self.scenario = with_sensors(scenario, sensors)
        self.action_mode, self.render_mode, self.camera = action_mode, render_mode, camera
        self.reward_config = RewardConfig.of(dict(reward) if isinstance(reward, Mapping) else reward)
        self._controller, self._options = controller, dict(options or {})
        self._allow_code = allow_code  # the scenario may name a controller file or module (its code runs)
        self._residual_scale, self._gain_range = float(residual_scale), float(gain_range)
        self._repeat = action_repeat
        sc = self.scenario
        low, high = observation_bounds(sc.duration_s, len(sc.stages))
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_MODES[action_mode][0],), dtype=np.float64)
        self._stage_names = [s.name for s in sc.stages]
        self.metadata = {**type(self).metadata, "render_fps": max(1, round(1.0 / (sc.control_dt_s * action_repeat)))}
        self._episode: Episode | None = None
        self._renderer: Any = None
        self._first_reset = True
        self._check_base()
        self.live_view: Any = _live_view() if render_mode == "human" else None

    # -- the Gymnasium API ---------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """A new run. ``seed`` is the run's seed (the sensor noise): the same seed, the same episode. Without one,
        the first episode takes the scenario's seed (the CLI run) and later ones a seed drawn from ``np_random``."""
        super().reset(seed=seed)
        run_seed = episode_seed(self, seed)
        self._end_episode()
        sinks: list = []
        if self.live_view is not None:  # the episode streamed as a paced run's (spacerobot_mj.output.live)
            from ..output import make_sinks

            sinks = make_sinks(None, self.scenario, mcap=False, live=self.live_view, realtime=1.0)
        ep = Episode(self.scenario, self._base(), run_seed, sinks)
        self._episode = ep
        if ep.result is not None:  # the controller's reset() failed: a run without a step
            raise RuntimeError(f"the run ended before its first step: {ep.result.message}")
        assert ep.plant is not None and ep.controller is not None
        base = ep.controller.controller
        self._compute = base.compute
        self._admittance = cast(Any, getattr(base, "admittance", None))
        if self.action_mode == "impedance":  # the configured gains (a controller object keeps the last episode's)
            self._admittance.K_Bt, self._admittance.B_Bt = self._K0, self._B0
        self._tau_max = ep.plant.ctrl_hi
        self._probe = TruthProbe(ep.plant)
        self._tau: np.ndarray | None = None
        return self._observation(), self._info(None)

    def step(self, action):
        ep = self._episode
        if ep is None or ep.result is not None:
            raise RuntimeError("step() before reset() or after the episode ended; call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(self.action_space.shape)
        values = a.tolist()  # plain floats: cheaper to check than numpy reductions on 2-4 numbers
        if not (min(values) >= -1.0 and max(values) <= 1.0):  # NaN passes through (the loop's failure)
            a = np.clip(a, -1.0, 1.0)
        law = self._law(a, any(values))
        cfg, dt, probe, reward = self.reward_config, self.scenario.control_dt_s, self._probe, 0.0
        for _ in range(self._repeat):
            going = ep.step(law)
            if going and ep.k == ep.n - 1:  # the final row: recorded with the same law, no integration follows it
                going = ep.step(law)
            ref = ep.ref
            assert ref is not None
            X_c = self._X_c(ep.last_state, ref.X_d)
            track, force, torque = probe.terms(X_c, ref.tracked, ref.axis, ref.F_yd, self._tau, dt)
            reward -= cfg.tracking * track + cfg.force * force + cfg.torque * torque
            if not going:
                break
        res = ep.result
        terminated = truncated = False
        if res is not None:
            success = bool(res.metrics["success"])
            if res.status != "ok":
                terminated, reward = True, reward - cfg.failure
            elif success:
                terminated, reward = True, reward + cfg.success
            else:
                truncated = True
        return self._observation(), float(reward), terminated, truncated, self._info(res)

    def render(self):
        """The current frame, ``(480, 640, 3)`` uint8, for ``render_mode="rgb_array"`` (None otherwise: "human"
        streams the episode as it steps)."""
        if self.render_mode != "rgb_array":
            return None
        ep = self._episode
        if ep is None or ep.plant is None:
            raise RuntimeError("render() before reset()")
        if self._renderer is None:
            from ..output.camera import Camera

            self._renderer = Camera(ep.plant.model, camera=self.camera)
        return self._renderer.render(ep.plant.data)

    def close(self) -> None:
        self._end_episode()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self.live_view is not None:
            self.live_view.close()

    # -- the run behind it ---------------------------------------------------------------------
    @property
    def episode(self) -> Episode | None:
        """The current run (``episode.result`` is its :class:`~spacerobot_mj.core.loop.RunResult` once it ended)."""
        return self._episode

    def _base(self) -> Any:
        return build_controller(self.scenario, self._controller, self._options or None, self._allow_code)

    def _check_base(self) -> None:
        """Impedance mode needs a base controller with an admittance (the bundled ones): say so at make(), and keep
        its configured gains."""
        if self.action_mode == "impedance":
            base = self._base().controller
            adm = cast(Any, getattr(base, "admittance", None))
            if not all(hasattr(adm, g) for g in ("K_Bt", "B_Bt")):
                raise ValueError(f"action_mode 'impedance' needs a base controller with admittance.K_Bt and "
                                 f"admittance.B_Bt (the bundled ones); {type(base).__name__} has none")  # fmt: skip
            self._K0, self._B0 = float(adm.K_Bt), float(adm.B_Bt)  # the gains at a = 0 [N/m], [N·s/m]

    def _law(self, a: np.ndarray, nonzero: bool = True):
        """This step's torque law ``law(obs, ref) -> tau`` [N·m] from the action (spacerobot_mj.gym.spaces)."""
        compute, mode = self._compute, self.action_mode
        if mode == "residual":
            if not nonzero:
                law = compute  # the base controller's own law: the CLI run, bit for bit
            else:
                r = a * self._residual_scale * self._tau_max

                def law(obs, ref):
                    return compute(obs, ref) + r
        elif mode == "torque":
            tau = a * self._tau_max

            def law(obs, ref):
                compute(obs, ref)  # X_c and the recorded state stay the base controller's
                return tau
        else:  # the gains are read only by this step's compute: set them now, in plain floats, and run it as is
            g, (a_K, a_B) = self._gain_range, a.tolist()
            self._admittance.K_Bt, self._admittance.B_Bt = self._K0 * g**a_K, self._B0 * g**a_B
            law = compute

        if self.reward_config.torque == 0.0:
            self._tau = None
            return law

        def recorded(obs, ref):  # keeps the commanded torque for the torque term
            self._tau = tau = law(obs, ref)
            return tau

        return recorded

    def _X_c(self, st: Any, X_d: np.ndarray) -> Any:
        """The base controller's compliant reference X_c (4) of the step just run (its ``state()``), else X_d."""
        X_c = st.get("X_c") if hasattr(st, "get") else None
        return X_c if X_c is not None and np.shape(X_c) == (4,) else X_d

    def _observation(self) -> np.ndarray:
        """The observation vector of the current step (the layout of :data:`spacerobot_mj.gym.spaces.OBSERVATION`)."""
        ep = self._episode
        assert ep is not None and ep.obs is not None and ep.ref is not None
        o, r = ep.obs, ep.ref
        # One list, in the order of OBSERVATION (tests/test_gym.py checks it against the controller's view).
        return np.array([o.t, *o.q_theta.tolist(), *o.q_theta_dot.tolist(), *o.wrist_force.tolist(), o.wrist_torque,
                         *r.X_d.tolist(), *r.X_d_dot.tolist(), r.F_yd, r.stage_index])  # fmt: skip

    def _info(self, res: Any) -> dict[str, Any]:
        ep = self._episode
        assert ep is not None and ep.ref is not None
        info: dict[str, Any] = {
            "t": float(ep.obs.t) if ep.obs is not None else 0.0,
            "stage": ep.ref.stage or self._stage_names[ep.ref.stage_index],
            "stage_index": int(ep.ref.stage_index),
            "success": False,
            "status": "running",
        }
        if res is not None:
            info.update(success=bool(res.metrics["success"]), status=res.status, metrics=res.metrics)
        return info

    def _end_episode(self) -> None:
        if self._episode is not None and self._episode.result is None:
            self._episode.close()
        self._episode = None
