"""The spatial robot through the registered Gymnasium ids (docs/gym.md, "The spatial robot")."""

import gymnasium
import numpy as np
import pytest

import spacerobot_mj.gym  # noqa: F401 - registers the ids
from spacerobot_mj.core.scenario import load_scenario, parse_scenario
from spacerobot_mj.core.spatial_run import run_spatial
from spacerobot_mj.gym.env import SpaceRobotEnv
from spacerobot_mj.gym.spatial_env import SpatialRobotEnv


def short(seconds: float = 0.05):
    sc = load_scenario("spatial_insertion_constant_friction")
    raw = dict(sc.raw)
    raw["duration_s"] = seconds
    raw["stages"] = [{**raw["stages"][0], "t_end": seconds, "settle_s": 0.0}]
    return parse_scenario(raw, sc.source)


def episode(env, action):
    obs, _ = env.reset()
    assert env.observation_space.contains(obs)
    total, steps = 0.0, 0
    while True:
        obs, r, term, trunc, info = env.step(action)
        total, steps = total + r, steps + 1
        if term or trunc:
            return total, steps, info


def metrics_without_wall(m):
    return {k: v for k, v in m.items() if k != "wall_time_s"}


def test_a_zero_action_episode_is_the_run_bit_for_bit():
    sc = short()
    env = gymnasium.make("spacerobot_mj/Insertion-v0", scenario=sc)
    assert isinstance(env.unwrapped, SpatialRobotEnv) and env.action_space.shape == (9,)
    _, steps, info = episode(env, np.zeros(9))
    assert steps == 51 and info["status"] == "ok"
    assert metrics_without_wall(info["metrics"]) == metrics_without_wall(run_spatial(sc).metrics)
    _, _, pushed = episode(env, np.full(9, 0.5))  # a residual torque moves the robot off the base law
    assert pushed["metrics"]["spec"]["max_abs"] != info["metrics"]["spec"]["max_abs"]


def test_a_planar_scenario_still_makes_the_planar_environment():
    env = gymnasium.make("spacerobot_mj/Insertion-v0")
    assert isinstance(env.unwrapped, SpaceRobotEnv)
    with pytest.raises(ValueError, match="not a spatial scenario"):
        SpatialRobotEnv("insertion_constant_friction")
