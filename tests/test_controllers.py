"""Controllers: the RBF law by hand, Lyapunov decrease, the oracle's accuracy, determinism, and the
[controllers] acceptance bar on ground truth with the default (uncertain) belief."""

import numpy as np
import pytest

from spacerobot_mj.controllers import DEFAULT_CONTROLLER, REGISTRY, RBFNetwork
from spacerobot_mj.core.loop import run
from spacerobot_mj.core.scenario import load_scenario, parse_scenario
from tests.helpers import hold_scenario

RBF_TOL = 1e-14  # the update is a few float operations: exact up to round-off
ORACLE_TOL = 1e-6  # [rad, m] acceptance bar: true-model computed torque on a smooth free-space path
SPEC = 1e-3  # [rad, m] Liu & Chen 2023, sec. 1
FLOOR_TOL_N = 0.1  # [N] measured force within 0.1 N of the physical floor / the static setpoint
V_DROP = 1e-6  # the S-term of V must fall by at least this factor over a 4 s hold


@pytest.mark.slow
def test_rbf_update_matches_hand_computation():
    net = RBFNetwork()
    y = np.arange(20, dtype=float).reshape(4, 5) * 0.05 - 0.4
    S = np.array([0.3, -0.2, 0.1, 0.05])
    dt = 1e-3
    f0 = net.output(y)
    assert np.all(f0 == 0.0)  # W_hat(0) = 0 (Table 2 / paper sec. 5)
    # Phi_ij = exp(-sum_d (y_id - c_j)^2 / (2 b^2)), c_j = -0.8 + 0.2 j, b = 3 (eq. 14, Table 2)
    c = -0.8 + 0.2 * np.arange(9)
    Phi = np.array([[np.exp(-sum((y[i, d] - c[j]) ** 2 for d in range(5)) / 18.0) for j in range(9)] for i in range(4)])
    np.testing.assert_allclose(net.Phi, Phi, rtol=RBF_TOL)
    net.update(S, dt)
    W1 = dt * 25.0 * (S[:, None] * Phi)  # eq. 16, Gamma = 25, from W = 0
    np.testing.assert_allclose(net.W_hat, W1, rtol=RBF_TOL)
    f1 = net.output(y)
    np.testing.assert_allclose(f1, (W1 * Phi).sum(axis=1), rtol=RBF_TOL)  # eq. 15
    net.update(S, dt)
    W2 = W1 + dt * 25.0 * (S[:, None] * Phi - 0.3 * W1)  # sigma = 0.3
    np.testing.assert_allclose(net.W_hat, W2, rtol=RBF_TOL)


@pytest.mark.slow
def test_lyapunov_S_term_decreases_on_a_hold():
    """V_S = 1/2 S^T M_X K_d^-1 S (eq. 19) of the paper's controller, nominal, free space."""
    r = run(parse_scenario(hold_scenario("rbf")))
    assert r.status == "ok"
    t, V = r.trajectory["t"], r.trajectory["controller.V"]
    hold = t >= 2.0
    assert V[hold][-1] < V_DROP * V[hold][0]
    env = [V[(t >= a) & (t < a + 0.5)].max() for a in np.arange(2.0, 6.0, 0.5)]
    assert all(b < a for a, b in zip(env, env[1:])), env


@pytest.mark.slow
def test_oracle_tracks_free_space_to_1e6():
    r = run(load_scenario("free_space_tracking"), "computed_torque")
    e = np.abs(r.trajectory["X_d"] - r.trajectory["X"]).max(axis=0)
    assert r.status == "ok"
    assert e.max() <= ORACLE_TOL, e


@pytest.mark.slow
@pytest.mark.parametrize("name", list(REGISTRY))
def test_every_controller_is_deterministic(name):
    sc = parse_scenario(hold_scenario(name, duration=3.0))
    a, b = run(sc, name), run(sc, name)
    assert set(a.trajectory) == set(b.trajectory)
    for k in ("tau", "X", "controller.X_c", "controller.W_norm", "controller.V"):
        if k in a.trajectory:
            np.testing.assert_array_equal(a.trajectory[k], b.trajectory[k])


@pytest.fixture(scope="module")
def default_runs():
    return {
        n: run(load_scenario(n)).metrics
        for n in ("insertion_constant_friction", "insertion_friction_jump", "extraction")
    }


@pytest.mark.slow
@pytest.mark.parametrize("name", ["insertion_constant_friction", "insertion_friction_jump", "extraction"])
def test_default_controller_meets_the_spec_on_ground_truth(default_runs, name):
    m = default_runs[name]
    assert m["controller"] == DEFAULT_CONTROLLER
    assert m["success"], m["message"]
    mx = m["spec"]["max_abs"]
    assert max(mx.values()) < SPEC, mx
    f = m["errors"]["force_n"]
    assert f["sliding"]["samples"] > 500
    assert abs(f["sliding"]["excess_over_floor_n"]) <= FLOOR_TOL_N
    if name != "insertion_constant_friction":  # 5.1 never holds the plug by static friction
        assert f["static"]["samples"] > 300
        assert abs(f["static"]["mean"]) <= FLOOR_TOL_N


@pytest.mark.slow
def test_paper_ablation_pd_worse_than_rbf_on_insertion():
    """The paper's Fig. 3: with the network off the insertion falls short (here: less depth)."""
    sc = load_scenario("insertion_constant_friction")
    depth = {c: run(sc, c).metrics["final_depth_m"] for c in ("rbf", "pd")}
    assert depth["pd"] < depth["rbf"] < 0.05 - SPEC, depth
