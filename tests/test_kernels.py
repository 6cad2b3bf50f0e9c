"""Every compiled control law against a plain numpy reference written from the paper's equations, on random
states (the model kernels have theirs in test_dynamics.py).

The kernels read the model at one state from a LAYOUT record; here its fields are random (an SPD M_X, any
J): a law only reads them, so consistency between the fields is not needed.
"""

import math

import numpy as np
import pytest

from spacerobot_mj.controllers.base import (
    IMPEDANCE_MODES,
    STUCK_FORCE_N,
    STUCK_SPEED_M_S,
    Admittance,
    impedance_kernel,
)
from spacerobot_mj.controllers.model_based import MODEL_BASED_LAW, model_based_torque_kernel
from spacerobot_mj.controllers.rbf import NO_NETWORK, RBF_LAW, RBFNetwork, rbf_law_kernel
from spacerobot_mj.model.task import LAYOUT

#: Relative agreement of a kernel and its reference [-]: a few dozen operations summed in other orders (and the
#: basis by its expanded square in the kernel), so round-off of some 1e-15 of the largest term.
LAW_REL_TOL = 1e-12
#: The same for the admittance's s_ddot (and X_c_ddot): the kernel differences s twice over dt = 1 ms, the
#: reference solves for s_ddot directly, so round-off of s grows by 1/dt² = 1e6 [-].
ACC_REL_TOL = 1e-9
#: Random states per test [-].
N_STATES = 200


def _close(got, want, what: str, tol: float = LAW_REL_TOL) -> None:
    scale = max(1.0, float(np.max(np.abs(want))))
    err = float(np.max(np.abs(np.asarray(got) - np.asarray(want))))
    assert err <= tol * scale, f"{what}: |kernel - reference| = {err:.3g} (scale {scale:.3g})"


def random_kin(rng) -> np.ndarray:
    """A LAYOUT record with random X, X_dot, c_X, J and an SPD M_X."""
    kin = np.zeros(1, dtype=LAYOUT)
    k = kin[0]
    k["X"] = rng.uniform([-0.2, 0.8, -0.2, 2.5], [0.2, 1.6, 0.6, 3.5])
    k["X_dot"] = rng.normal(0.0, 0.2, 4)
    k["c_X"] = rng.normal(0.0, 3.0, 4)
    k["J"] = rng.normal(0.0, 1.0, (4, 4))
    A = rng.normal(0.0, 1.0, (4, 4))
    k["M_X"] = A @ A.T + 4.0 * np.eye(4)
    return kin


def random_imp(rng, mode: int) -> np.ndarray:
    """An IMPEDANCE record at a random compliant reference (as impedance_kernel leaves it)."""
    imp = Admittance(M_Bt=5.0, B_Bt=300.0, K_Bt=12000.0).rec
    a = imp[0]
    a["dt"], a["mode"] = 1e-3, mode
    a["n"] = [0.0, 0.0, -1.0, 0.0]
    a["F_yd"] = rng.uniform(0.0, 20.0)
    a["X_c"] = rng.uniform([-0.2, 0.8, -0.2, 2.5], [0.2, 1.6, 0.6, 3.5])
    a["X_c_dot"], a["X_c_ddot"] = rng.normal(0.0, 0.2, 4), rng.normal(0.0, 1.0, 4)
    return imp


def random_network(rng, gamma: float = 25.0, sigma: float = 0.3) -> RBFNetwork:
    net = RBFNetwork(gamma=gamma, sigma=sigma)
    net.W_hat[:] = rng.normal(0.0, 2.0, net.W_hat.shape)
    return net


# -- numpy references, one equation a line (Liu & Chen 2023) --------------------------------------------------


def basis_reference(y: np.ndarray, c: np.ndarray, b: float) -> np.ndarray:
    """Phi_ij = exp(-||y_i - c_j 1||² / (2 b²)) (eq. 14)."""
    return np.exp(-((y[:, None, :] - c[None, :, None]) ** 2).sum(axis=2) / (2.0 * b * b))


def network_reference(W_hat, c, b, Gamma, sigma, y, S, dt):
    """f_hat = W_hat^T Phi (eq. 15) and the updated weights W_hat + dt Gamma (S Phi - sigma W_hat) (eq. 16)."""
    Phi = basis_reference(y, c, b)
    f_hat = (W_hat * Phi).sum(axis=1)
    return f_hat, W_hat + dt * Gamma * (S[:, None] * Phi - sigma * W_hat)


def rbf_law_reference(K_d, K_P, K_v, net: RBFNetwork | None, dt, X, X_dot, M_X, X_c, X_c_dot, X_c_ddot):
    """(tau_X, S, f_hat, W_hat after, V_S) of eq. 10-17, 19."""
    X_delta, X_delta_dot = X_c - X, X_c_dot - X_dot  # eq. 10
    S = K_d * X_delta_dot + K_P * X_delta  # eq. 11
    f_hat, W_new = np.zeros(4), None
    if net is not None:
        y = np.stack([X_delta, X_delta_dot, X_c, X_c_dot, X_c_ddot], axis=1)  # eq. 14
        f_hat, W_new = network_reference(net.W_hat, net.centres, net.width, net.gamma, net.sigma, y, S, dt)
    tau_X = f_hat + K_v * S  # eq. 17
    V_S = 0.5 * S @ M_X @ S / K_d  # eq. 19, first term
    return tau_X, S, f_hat, W_new, V_S


def wrench_reference(fw, m_w, theta_Bt, L_t):
    """The wrist wrench as a generalized force in X: force at B_t in the carrier frame, clockwise moment."""
    R = np.array([[math.cos(theta_Bt), math.sin(theta_Bt)], [-math.sin(theta_Bt), math.cos(theta_Bt)]])
    f = R @ fw
    u = np.array([math.sin(theta_Bt), math.cos(theta_Bt)])  # the plug axis
    r = -L_t * u  # wrist from B_t
    return np.array([0.0, f[0], f[1], -(m_w + (r[0] * f[1] - r[1] * f[0]))])


def model_based_reference(g, net, kin, imp, fw, m_w, L_t, holding):
    """(tau_theta, tau_X, S, f_hat, W_hat after, V) of the model-based inner law (docs/controllers.md)."""
    k, a = kin[0], imp[0]
    K_P, K_D = g["omega"] ** 2, 2.0 * g["zeta"] * g["omega"]
    W = g["W_extra"].copy()
    if g["wrist_feedforward"] and holding:
        W = W + wrench_reference(fw, m_w, k["X"][3], L_t)
    acc = a["X_c_ddot"] + K_D * (a["X_c_dot"] - k["X_dot"]) + K_P * (a["X_c"] - k["X"])
    tau_X = k["M_X"] @ acc + k["c_X"] + W  # eq. 9, inverted
    S, f_hat, W_new, V = np.zeros(4), np.zeros(4), None, 0.0
    if g["adaptive"]:
        X_delta, X_delta_dot = a["X_c"] - k["X"], a["X_c_dot"] - k["X_dot"]
        S = X_delta_dot + g["lam"] * X_delta
        y = np.stack([X_delta, X_delta_dot, a["X_c"], a["X_c_dot"], a["X_c_ddot"]], axis=1) / g["scale"]
        f_hat, W_new = network_reference(net.W_hat, net.centres, net.width, net.gamma, net.sigma, y, S, g["dt"])
        tau_X = tau_X + k["M_X"] @ f_hat
        V = 0.5 * S @ k["M_X"] @ S
    if g["force_feedforward"] and a["mode"] != 0:
        tau_X = tau_X + a["n"] * a["F_yd"]  # eq. 28 read as a force feedforward
    return k["J"].T @ tau_X, tau_X, S, f_hat, W_new, V


def impedance_reference(gains: dict, x, dt, mode: str, X, X_dot, fw, X_d, X_d_dot, X_d_ddot, n, F_yd):
    """(X_c, X_c_dot, X_c_ddot, x after, F_meas) of eq. 6-7 as an admittance, by backward differences."""
    theta = X[3]
    f = np.array([[math.cos(theta), math.sin(theta)], [-math.sin(theta), math.cos(theta)]]) @ fw
    F_meas = f @ n[1:3]
    s, s_dot, s_ddot, F_i = x
    if mode != "off":
        e_F = F_yd - (F_meas if mode == "measured" else 0.0)
        if gains["force_integral"] > 0.0:
            stuck = abs(F_meas) > STUCK_FORCE_N and abs(n @ X_dot) < STUCK_SPEED_M_S
            F_i = F_i + dt * gains["force_integral"] * e_F if stuck else F_i - dt * gains["integral_leak"] * F_i
            e_F = e_F + F_i
        M, B, K = gains["M_Bt"], gains["B_Bt"], gains["K_Bt"]
        # eq. 6 at the new step, solved for s_ddot' with s_dot' = s_dot + dt s_ddot', s' = s + dt s_dot'.
        s_ddot = (e_F - B * s_dot - K * (s + dt * s_dot)) / (M + B * dt + K * dt**2)
        s_dot = s_dot + dt * s_ddot
        s = s + dt * s_dot
    else:
        s = s_dot = s_ddot = 0.0
    return X_d + n * s, X_d_dot + n * s_dot, X_d_ddot + n * s_ddot, np.array([s, s_dot, s_ddot, F_i]), F_meas


# -- tests ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("adaptive", [True, False])
def test_rbf_law_kernel_matches_the_reference(adaptive):
    rng = np.random.default_rng(20)
    for _ in range(N_STATES):
        kin, imp = random_kin(rng), random_imp(rng, mode=1)
        net = random_network(rng) if adaptive else None
        law = np.zeros(1, dtype=RBF_LAW)
        K_d, K_P, K_v = rng.uniform(1.0, 10.0, 3)
        law["K_d"], law["K_P"], law["K_v"], law["dt"] = K_d, K_P, K_v, 1e-3
        k, a = kin[0], imp[0]
        want = rbf_law_reference(K_d, K_P, K_v, net, 1e-3, k["X"], k["X_dot"], k["M_X"], a["X_c"], a["X_c_dot"],
                                 a["X_c_ddot"])  # fmt: skip
        V = rbf_law_kernel(law, net.rec if net is not None else NO_NETWORK, kin, imp)
        _close(law["tau_X"][0], want[0], "tau_X (eq. 17)")
        _close(law["S"][0], want[1], "S (eq. 11)")
        _close(law["f_hat"][0], want[2], "f_hat (eq. 15)")
        if net is not None:
            _close(net.W_hat, want[3], "W_hat (eq. 16)")
        _close(V, want[4], "V_S (eq. 19)")


@pytest.mark.parametrize(
    "adaptive, wrist, force_ff, holding, mode",
    [(True, True, False, True, 1), (False, True, False, True, 2), (True, False, True, False, 1),
     (False, True, True, True, 0)],
)  # fmt: skip
def test_model_based_torque_kernel_matches_the_reference(adaptive, wrist, force_ff, holding, mode):
    rng = np.random.default_rng(21)
    for _ in range(N_STATES):
        kin, imp = random_kin(rng), random_imp(rng, mode)
        net = random_network(rng, gamma=500.0, sigma=0.01)
        law = np.zeros(1, dtype=MODEL_BASED_LAW)
        g = law[0]
        g["omega"], g["zeta"], g["lam"], g["dt"] = rng.uniform(5.0, 30.0), rng.uniform(0.5, 1.5), 10.0, 1e-3
        g["scale"] = [1e-2, 1e-1, 2.0, 0.1, 0.1]
        g["adaptive"], g["wrist_feedforward"], g["force_feedforward"] = adaptive, wrist, force_ff
        g["W_extra"] = rng.normal(0.0, 0.5, 4)
        fw, m_w, L_t = rng.normal(0.0, 10.0, 2), rng.normal(0.0, 1.0), 0.1
        want = model_based_reference(g.copy(), net, kin, imp, fw, m_w, L_t, holding)
        V = model_based_torque_kernel(law, net.rec if adaptive else NO_NETWORK, kin, imp, fw, m_w, L_t, holding)
        _close(g["tau"], want[0], "tau_theta = J^T tau_X (eq. 9)")
        _close(g["tau_X"], want[1], "tau_X")
        if adaptive:
            _close(g["S"], want[2], "S")
            _close(g["f_hat"], want[3], "f_hat (eq. 15)")
            _close(net.W_hat, want[4], "W_hat (eq. 16)")
        _close(V, want[5], "V")


@pytest.mark.slow
@pytest.mark.parametrize("mode", IMPEDANCE_MODES)
def test_impedance_kernel_matches_the_reference(mode):
    """Over a run of steps (the state carries over), with the static-force integral on, stuck and sliding."""
    rng = np.random.default_rng(22)
    gains = {"M_Bt": 5.0, "B_Bt": 300.0, "K_Bt": 12000.0, "force_integral": 200.0, "integral_leak": 5.0}
    adm = Admittance(**gains)
    imp = adm.rec
    imp["dt"], imp["mode"] = 1e-3, IMPEDANCE_MODES.index(mode)
    x = np.zeros(4)
    n = np.array([0.0, 0.0, -1.0, 0.0])
    for i in range(N_STATES):
        kin = random_kin(rng)
        if i % 2:  # stuck: the plug does not move along n
            kin["X_dot"][0][2] = rng.uniform(-1e-4, 1e-4)
        fw = rng.normal(0.0, 10.0, 2)
        X_d, X_d_dot, X_d_ddot = rng.normal(0.0, 1.0, (3, 4))
        F_yd = rng.uniform(0.0, 20.0)
        k = kin[0]
        want = impedance_reference(gains, x, 1e-3, mode, k["X"], k["X_dot"], fw, X_d, X_d_dot, X_d_ddot, n, F_yd)
        F_meas = impedance_kernel(imp, kin, fw, X_d, X_d_dot, X_d_ddot, n, F_yd)
        a = imp[0]
        _close(a["X_c"], want[0], "X_c (eq. 7)")
        _close(a["X_c_dot"], want[1], "X_c_dot")
        _close(a["X_c_ddot"], want[2], "X_c_ddot", ACC_REL_TOL)
        _close(adm.x, want[3], "admittance state (eq. 6)", ACC_REL_TOL)
        _close(F_meas, want[4], "F_meas")
        x = want[3]
