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
from spacerobot_mj.controllers.compliance import TipCompliance, tip_compliance_kernel
from spacerobot_mj.controllers.model_based import (
    MODEL_BASED_LAW,
    NO_COMPLIANCE,
    contact_wrench_kernel,
    model_based_torque_kernel,
)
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


def contact_wrench_reference(g, F_prev, kin, fw, m_w, L_t, holding, n):
    """(the fed-forward contact wrench, the low-passes' state): W_extra plus the wrist wrench in X; its component
    along n, F_n = n W, and the rest, W - F_n n, each through its first-order low-pass."""
    W = g["W_extra"].copy()
    if g["wrist_feedforward"] and holding:
        W = W + wrench_reference(fw, m_w, kin[0]["X"][3], L_t)
    if g["ff_alpha"] >= 1.0 and g["ff_alpha_lat"] >= 1.0:
        return W, None
    F_n = n @ W
    W_lat = W - F_n * n
    if F_prev is not None:
        F_n = (1.0 - g["ff_alpha"]) * F_prev[0] + g["ff_alpha"] * F_n
        W_lat = (1.0 - g["ff_alpha_lat"]) * F_prev[1] + g["ff_alpha_lat"] * W_lat
    return W_lat + F_n * n, (F_n, W_lat)


def model_based_reference(g, net, kin, imp, fw, m_w, L_t, holding):
    """(tau_theta, tau_X, S, f_hat, W_hat after, V) of the model-based inner law (docs/controllers.md)."""
    k, a = kin[0], imp[0]
    K_P, K_D = g["omega"] ** 2, 2.0 * g["zeta"] * g["omega"]
    W, _ = contact_wrench_reference(g, None, kin, fw, m_w, L_t, holding, a["n"])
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
        g["ff_alpha"] = g["ff_alpha_lat"] = 1.0
        fw, m_w, L_t = rng.normal(0.0, 10.0, 2), rng.normal(0.0, 1.0), 0.1
        want = model_based_reference(g.copy(), net, kin, imp, fw, m_w, L_t, holding)
        contact_wrench_kernel(law, NO_COMPLIANCE, imp, kin, fw, m_w, L_t, holding)
        V = model_based_torque_kernel(law, net.rec if adaptive else NO_NETWORK, kin, imp)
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


def test_contact_wrench_kernel_low_pass_matches_the_reference():
    """The fed-forward wrench through its first-order low-pass, over a run of steps (the filter's state carries)."""
    rng = np.random.default_rng(23)
    law = np.zeros(1, dtype=MODEL_BASED_LAW)
    g = law[0]
    g["wrist_feedforward"], g["ff_alpha"], g["ff_alpha_lat"] = True, 0.39, 0.49
    F_prev = None
    for i in range(N_STATES):
        kin, imp = random_kin(rng), random_imp(rng, mode=2)
        imp["n"] = [0.0, 0.0, -1.0 if i % 3 else 1.0, 0.0]
        g["W_extra"] = rng.normal(0.0, 0.5, 4)
        fw, m_w, holding = rng.normal(0.0, 10.0, 2), rng.normal(0.0, 1.0), bool(rng.integers(2))
        want, F_prev = contact_wrench_reference(g.copy(), F_prev, kin, fw, m_w, 0.1, holding, imp["n"][0])
        contact_wrench_kernel(law, NO_COMPLIANCE, imp, kin, fw, m_w, 0.1, holding)
        _close(g["W"], want, "W through its low-passes along and across n")


def tip_compliance_reference(c: TipCompliance, x, F_det, active, mode, n, W, X_c, X_c_dot, X_c_ddot, M_X, dt):
    """(X_c, X_c_dot, X_c_ddot, x after, F_det after, active after) of the selective compliance about the tip
    (docs/controllers.md): M_c s'' + B s' + K s = -F, F = G^T W, solved for s'' at the new step; the switch on a
    first-order low-pass of F."""
    if mode == 0 or not c.enabled or n[1] != 0.0 or n[3] != 0.0:
        return X_c, X_c_dot, X_c_ddot, np.zeros((3, 2)), np.zeros(2), False
    th = X_c[3]
    G = np.array([[0.0, 0.0], [1.0, c.centre_m * math.cos(th)], [0.0, -c.centre_m * math.sin(th)], [0.0, 1.0]])
    F = G.T @ W  # [F_x, M_P]: the generalized forces of the two channels by virtual work
    if not active:
        a_det = dt / (dt + 1.0 / (2.0 * math.pi * c.detect_hz))
        F_det = F_det + a_det * (F - F_det)
        active = bool(abs(F_det[0]) > c.F_on or abs(F_det[1]) > c.M_on)
        if not active:
            return X_c, X_c_dot, X_c_ddot, x, F_det, False
    M = G.T @ M_X @ G if c.model_inertia else np.diag([c.M_x, c.M_theta])
    B, K = np.diag([c.B_x, c.B_theta]), np.diag([c.K_x, c.K_theta])
    s, s_dot = x[0], x[1]
    s_ddot = np.linalg.solve(M + B * dt + K * dt**2, -F - B @ s_dot - K @ (s + dt * s_dot))
    s_dot = s_dot + dt * s_ddot
    s = s + dt * s_dot
    return X_c + G @ s, X_c_dot + G @ s_dot, X_c_ddot + G @ s_ddot, np.array([s, s_dot, s_ddot]), F_det, True


@pytest.mark.parametrize("model_inertia", [False, True])
@pytest.mark.parametrize("n", [[0.0, 0.0, -1.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.6, -0.8, 0.0]])
def test_tip_compliance_kernel_matches_the_reference(n, model_inertia):
    """Over a run of steps: off below the thresholds, switched on by a lasting lateral force or moment, off again
    (and reset) when the impedance switches off; never on for a task axis with a lateral component."""
    rng = np.random.default_rng(24)
    n = np.array(n)
    c = TipCompliance(model_inertia=model_inertia)
    comp = c.rec
    c.set_dt(1e-3)
    x, F_det, active = np.zeros((3, 2)), np.zeros(2), False
    for i in range(N_STATES):
        mode = 0 if 120 <= i < 130 else 2
        kin, imp = random_kin(rng), random_imp(rng, mode)
        imp["n"] = n
        a = imp[0]
        scale = 0.5 if i < 30 else 8.0  # below the thresholds first, then above
        W = np.array([0.0, *rng.normal(scale, scale, 2), rng.normal(0.04 * scale, 0.04 * scale)])
        want = tip_compliance_reference(c, x, F_det, active, mode, n, W, a["X_c"].copy(), a["X_c_dot"].copy(),
                                        a["X_c_ddot"].copy(), kin[0]["M_X"], 1e-3)  # fmt: skip
        tip_compliance_kernel(comp, imp, kin, W)
        _close(a["X_c"], want[0], "X_c with the tip compliance")
        _close(a["X_c_dot"], want[1], "X_c_dot")
        _close(a["X_c_ddot"], want[2], "X_c_ddot", ACC_REL_TOL)
        _close(comp["x"][0], want[3], "compliance state", ACC_REL_TOL)
        _close(comp["F_det"][0], want[4], "the switch's low-passed forces")
        assert bool(comp["active"][0]) == want[5], f"step {i}: active {comp['active'][0]}, reference {want[5]}"
        x, F_det, active = want[3], want[4], want[5]
        if i == 29:
            assert not active, "switched on below the thresholds"
    assert active == (n[1] == 0.0), "on at the end exactly when n has no lateral component"


def test_tip_compliance_turns_about_the_nose_centre():
    """A rotation s_phi about P = B_t - L_c u moves B_t by L_c (cos theta, -sin theta) s_phi (Liu & Chen 2023, eq. 4:
    u = (sin theta, cos theta)); and a wall force through P (a normal force on the round nose) turns nothing."""
    c = TipCompliance(centre_m=0.01, F_on=0.0, M_on=0.0)
    comp = c.rec
    c.set_dt(1e-3)
    imp = Admittance().rec
    imp["mode"], imp["n"] = 2, [0.0, 0.0, -1.0, 0.0]
    th = math.pi + 0.02
    imp["X_c"] = [0.0, 1.178, 0.0, th]
    u = np.array([math.sin(th), math.cos(th)])
    f = np.array([3.0, -2.0])  # a force on the plug through P: moment about B_t = (P - B_t) x f
    r = -c.centre_m * u
    m_cw = -(r[0] * f[1] - r[1] * f[0])  # clockwise moment about B_t (X's theta channel)
    W = np.array([0.0, f[0], f[1], m_cw])
    tip_compliance_kernel(comp, imp, random_kin(np.random.default_rng(25)), W)
    assert comp["active"][0]
    assert abs(comp["x"][0][0][1]) < 1e-15, "a force through the nose centre must not turn the plug"
    s_x = comp["x"][0][0][0]
    assert s_x < 0.0  # the gripper pushes +x on the plug: the reference yields -x
    _close(imp["X_c"][0][1], 1.178 + s_x, "x_Bt shifted by s_x alone")
