"""spacerobot_mj.gym: the registered ids pass Gymnasium's checker; a zero-residual episode is the CLI run (metrics
bit for bit); seeded resets repeat; the action modes reach the actuators as documented;
failures terminate; the observation is what the controller sees; frames; the async vector env steps."""

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import spacerobot_mj as sr
import spacerobot_mj.gym as srg
from spacerobot_mj.gym.spaces import OBSERVATION, observation_slices
from tests.helpers import same_metrics

NOISE_N = 0.5  # wrist force noise for the seed tests [N]: large enough that two seeds surely differ
STEPS = 200  # the acceptance bar: 200 steps finite
SL = observation_slices()


def make(id_="spacerobot_mj/Insertion-v0", **kw):
    return gymnasium.make(id_, disable_env_checker=True, **kw).unwrapped


@pytest.mark.parametrize("env_id", list(srg.ENV_IDS))
def test_every_registered_id_passes_the_env_checker_without_a_warning(env_id):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gymnasium.make(env_id, render_mode="rgb_array")
        check_env(env.unwrapped)
        env.close()
    assert [str(w.message) for w in caught] == []
    assert env.unwrapped.scenario.name == srg.ENV_IDS[env_id]


@pytest.mark.slow
def test_a_zero_residual_episode_is_the_cli_run():
    """Bit for bit (its speed against the CLI run is benchmarks/gym_bench.py's)."""
    sc = sr.load_scenario("insertion_constant_friction")
    env = make()

    def episode():
        env.reset()
        steps, done, zero = 0, False, np.zeros(4)
        while not done:
            _, reward, terminated, truncated, info = env.step(zero)
            steps, done = steps + 1, terminated or truncated
        return steps, reward, terminated, truncated, info

    cli = sr.run(sc)
    steps, reward, terminated, truncated, info = episode()
    assert np.isfinite(reward)
    assert terminated and not truncated and info["success"] and info["status"] == "ok"
    assert steps == round(sc.duration_s / sc.control_dt_s)  # one step per control period, the final row included
    assert cli.metrics["success"]
    same_metrics(info["metrics"], cli.metrics)


def _rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out, rewards = [obs], []
    for a in actions:
        obs, r, terminated, truncated, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        assert not (terminated or truncated)
    return np.array(out), np.array(rewards)


def test_a_seeded_reset_repeats_the_episode_and_another_seed_changes_the_noise():
    env = make(sensors={"wrist_noise_n": NOISE_N})
    actions = np.random.default_rng(0).uniform(-0.2, 0.2, (STEPS, 4))
    a, ra = _rollout(env, 7, actions)
    b, rb = _rollout(env, 7, actions)
    c, _ = _rollout(env, 8, actions)
    assert np.isfinite(a).all() and np.isfinite(ra).all()
    assert np.array_equal(a, b) and np.array_equal(ra, rb)
    assert not np.array_equal(a[:, SL["wrist_force"]], c[:, SL["wrist_force"]])
    assert env.observation_space.contains(a[-1])


class _Spy:
    """The default controller, keeping what it was given."""

    def __init__(self):
        self.inner = sr.load_controller(sr.DEFAULT_CONTROLLER).controller
        self.seen = []

    def reset(self, belief, dt):
        self.inner.reset(belief, dt)

    def compute(self, obs, ref):
        self.seen.append(np.concatenate([[obs.t], obs.q_theta, obs.q_theta_dot, obs.wrist_force, [obs.wrist_torque]]))
        return self.inner.compute(obs, ref)

    def state(self):
        return self.inner.state()


@pytest.mark.parametrize("sensors", [{"wrist_noise_n": NOISE_N}, {"preset": "realistic"}], ids=["noise", "realistic"])
def test_the_observation_is_what_the_controller_sees_noise_included(sensors):
    spy = _Spy()
    env = make(controller=spy, sensors=sensors)
    obs, _ = env.reset(seed=1)
    rows = [obs]
    for _ in range(20):
        rows.append(env.step(np.zeros(4))[0])
    sensed = np.array(rows)[:20, : SL["wrist_torque"].stop]
    assert sum(size for _, size, _, _ in OBSERVATION) == env.observation_space.shape[0]
    assert np.array_equal(sensed, np.array(spy.seen))
    plant = env.episode.plant
    true_force = plant.data.sensordata[plant.ix.sensor_wrist_force : plant.ix.sensor_wrist_force + 2]
    assert not np.array_equal(rows[-1][SL["wrist_force"]], true_force)  # sensed, not the truth


def _torque_at_step_0(**kw):
    env = make(**kw)
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("mode", ["residual", "torque", "impedance"])
def test_each_action_mode_reaches_the_actuators_as_documented(mode):
    ref = _torque_at_step_0()
    ref.step(np.zeros(4))
    env = _torque_at_step_0(action_mode=mode)
    plant, base = env.episode.plant, env.episode.controller.controller
    a = np.array([0.5, -0.25, 1.0, -1.0])[: env.action_space.shape[0]]
    env.step(a)
    tau, tau_ref = plant.data.ctrl[plant.ix.act_robot], ref.episode.plant.data.ctrl[plant.ix.act_robot]
    tau_max = plant.ctrl_hi
    if mode == "residual":
        np.testing.assert_allclose(tau - tau_ref, a * 0.1 * tau_max, rtol=1e-12, atol=1e-12)
    elif mode == "torque":
        assert np.array_equal(tau, a * tau_max)
    else:
        adm = base.admittance
        assert (adm.K_Bt, adm.B_Bt) == (12000.0 * 4.0**0.5, 300.0 * 4.0**-0.25)
        assert np.array_equal(tau, tau_ref)  # stage 0 has impedance "off": the gains change nothing there


def test_a_failing_step_terminates_with_the_failure_penalty_and_the_metrics():
    env = make(reward={"tracking": 0.0, "force": 0.0, "failure": 7.0})
    env.reset(seed=0)
    for _ in range(10):
        assert env.step(np.zeros(4))[2:4] == (False, False)
    _, reward, terminated, truncated, info = env.step(np.full(4, np.nan))  # a non-finite torque: the loop's failure
    assert terminated and not truncated and info["status"] == "diverged" and not info["success"]
    assert reward == -7.0 and "non-finite torque at step 10" in info["metrics"]["message"]
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(np.zeros(4))


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["spacerobot_mj/Insertion-v0", "spacerobot_mj/Extraction-v0"])
def test_the_reward_reads_the_recorded_ground_truth_row_by_row(env_id):
    """The reward's X and F_meas (TruthProbe) after each step are the recorder's X and F_meas of the state that step
    reached (row k + 1), to the bit: one derivation (sim.angles, the wrist-force kernel), the plug tip tracked (5.1)
    and the gripper (5.3)."""
    env = make(env_id)
    env.reset()
    X, F, done = [], [], False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.zeros(4))
        ref = env.episode.ref
        X.append(env._probe.X(ref.tracked))
        F.append(env._probe.wrist_force_along(ref.axis))
        done = terminated or truncated
    T = env.episode.result.trajectory
    assert len(X) == T.length - 1
    np.testing.assert_array_equal(np.array(X), T["X"][1:])
    np.testing.assert_array_equal(np.array(F), T["F_meas"][1:])
    env.close()


def test_action_repeat_holds_the_action_and_sums_the_rewards():
    one, held = make(), make(action_repeat=5)
    one.reset(seed=0), held.reset(seed=0)
    a = np.array([0.3, -0.2, 0.1, 0.05])
    rewards = [one.step(a)[1] for _ in range(15)]
    obs = [held.step(a) for _ in range(3)]
    assert np.array_equal(obs[-1][0], one._observation()) and obs[-1][0][SL["t"]] == pytest.approx(0.015)
    assert obs[-1][1] == pytest.approx(sum(rewards[10:]), rel=1e-12)
    assert held.metadata["render_fps"] == 200 and one.metadata["render_fps"] == 1000
    with pytest.raises(ValueError, match="action_repeat"):
        make(action_repeat=0)


def test_the_reward_is_configurable_term_by_term():
    env = make(action_mode="torque", reward={"tracking": 0.0, "force": 0.0, "torque": 1.0})
    env.reset(seed=0)
    _, reward, *_ = env.step(np.full(4, 0.5))
    assert reward == pytest.approx(-4 * 0.25, rel=1e-12)
    env = make(reward={"torque": 0.0})
    env.reset(seed=0)
    assert env.step(np.zeros(4))[1] < 0.0  # the tracking error is never exactly zero
    with pytest.raises(ValueError, match="unknown term 'trackin'"):
        make(reward={"trackin": 1.0})
    with pytest.raises(ValueError, match="action_mode 'joint'"):
        make(action_mode="joint")


class _Bare:
    def compute(self, obs, ref):
        return np.zeros(4)


def test_impedance_mode_needs_a_controller_with_an_admittance_and_restores_its_gains():
    with pytest.raises(ValueError, match="admittance"):
        make(action_mode="impedance", controller=_Bare())
    env = make(action_mode="residual", controller=_Bare())
    env.reset(seed=0)
    assert env.step(np.zeros(4))[0].shape == env.observation_space.shape
    # A controller object lives across episodes: each reset starts from its configured gains again.
    ctrl = sr.load_controller(sr.DEFAULT_CONTROLLER).controller
    env = make(action_mode="impedance", controller=ctrl)
    env.reset(seed=0)
    env.step(np.ones(2))
    assert ctrl.admittance.K_Bt == 48000.0
    env.reset(seed=0)
    assert (ctrl.admittance.K_Bt, ctrl.admittance.B_Bt) == (12000.0, 300.0)


def test_rgb_array_frames_are_640x480_and_show_the_scene():
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    env.close()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank frame
    assert make().render() is None


def test_make_vec_async_with_two_envs_steps_as_the_single_env():
    single = make()
    single.reset(seed=0)
    venv = gymnasium.make_vec("spacerobot_mj/Insertion-v0", num_envs=2, vectorization_mode="async")
    try:
        obs, _ = venv.reset(seed=0)
        for _ in range(20):
            obs, reward, terminated, truncated, _ = venv.step(np.zeros((2, 4)))
            one = single.step(np.zeros(4))[0]
    finally:
        venv.close()
    assert obs.shape == (2, 22) and np.isfinite(reward).all() and not (terminated.any() or truncated.any())
    assert np.array_equal(obs[0], one) and np.array_equal(obs[1], one)  # no noise: the seed changes nothing
