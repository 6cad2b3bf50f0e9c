"""PPC baseline on a pure-analytic plant (no MuJoCo): funnel, accuracy, determinism, estimator.

The plant is the analytic reduced model M_theta q_ddot + c_theta = tau + J_Bt^T D_ext
(Liu & Chen 2023, eq. 3), integrated with classical RK4 at a step much finer than the control
period; the controller holds its torque over each period (zero-order hold).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacerobot_mj.controllers.base import Observation, Reference  # noqa: E402
from spacerobot_mj.controllers.ppc import PPCController, barrier  # noqa: E402
from spacerobot_mj.model import TABLE1, TaskModel, plug_pose  # noqa: E402

#: Control period [s]: the MJCF's physics step (models/space_robot/scene.xml, 1 ms).
DT = 1e-3
#: RK4 substeps per control period [-]: h = 0.25 ms, ~40x below the fastest closed-loop time constant.
SUBSTEPS = 4
#: The paper's initial pose q_theta (Liu & Chen 2023, sec. 5.1: x_Bt = 1.700, y_Bt = 0.5196) [rad].
Q0 = np.array([0.0, math.pi / 6, math.pi / 3, math.pi / 3])
#: Stage-1 target (Liu & Chen 2023, sec. 5.1, with theta_Bt = pi for the paper's 3.14) [rad, m, m, rad].
X_GOAL = np.array([0.0, 1.178, 0.05, math.pi])
#: Stage-1 duration [s] (Liu & Chen 2023, sec. 5.1).
T_APPROACH = 5.0
#: Torque limit of the scenarios [N·m].
TAU_LIMIT = 100.0

#: Final tracking error bound [rad, m] (the target set for this baseline, ~2x rho_inf = 5e-4).
FINAL_ERROR_TOL = 1e-3
#: Largest admissible |e_i| / rho_i [-]: strictly inside the funnel (the clip is at 0.999).
FUNNEL_TOL = 0.999
#: Relative error of D_hat vs a constant disturbance after settling [-]: at rest the velocity terms
#: of D vanish and the estimator is exact for constant D, leaving round-off and a e^-40 transient.
ESTIMATOR_REL_TOL = 1e-6
#: Settling time before the estimator is checked [s]: 40 tracking time constants (1/omega = 0.05 s).
ESTIMATOR_SETTLE = 2.0
#: Length of the inertia-only run [s]: 0.2 s of the moving approach, the estimator and M_X_dot active.
INERTIA_RUN = 0.2


def quintic(x0: np.ndarray, x1: np.ndarray, T: float, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest quintic x0 -> x1 in T [s]: position, velocity, acceleration at t."""
    s = min(max(t / T, 0.0), 1.0)
    d = x1 - x0
    if t >= T:
        return x1.copy(), np.zeros_like(d), np.zeros_like(d)
    p = 10 * s**3 - 15 * s**4 + 6 * s**5
    v = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
    a = (60 * s - 180 * s**2 + 120 * s**3) / T**2
    return x0 + d * p, d * v, d * a


_MODELS: dict[int, TaskModel] = {}


def rhs(params, y: np.ndarray, tau: np.ndarray, D_ext: np.ndarray) -> np.ndarray:
    """[q_dot, q_ddot] of M_theta q_ddot + c_theta = tau + J^T D_ext (Liu & Chen 2023, eq. 3).

    M_theta, c_theta and J_Bt from the compiled model (TaskModel, checked against the numpy forms
    ``reduced_dynamics`` and ``plug_jacobian`` to 1e-9 in tests/test_dynamics.py): 16 calls per control step.
    """
    q, qd = y[:4], y[4:]
    tm = _MODELS.get(id(params))
    if tm is None or tm.params is not params:
        tm = _MODELS[id(params)] = TaskModel(params)
    tm.update(q, qd)
    gen = tau + tm.J.T @ D_ext
    return np.concatenate([qd, np.linalg.solve(tm.M_theta, gen - tm.c_theta)])


def simulate(
    T: float,
    reference,
    D_ext: np.ndarray | None = None,
    plant_params=TABLE1,
    controller: PPCController | None = None,
) -> dict[str, np.ndarray]:
    """Closed loop on the analytic plant for T [s]; returns logged arrays."""
    ctrl = controller or PPCController(params=TABLE1, dt=DT, tau_limit=TAU_LIMIT)
    D_ext = np.zeros(4) if D_ext is None else np.asarray(D_ext, dtype=float)
    y = np.concatenate([Q0, np.zeros(4)])
    h = DT / SUBSTEPS
    n = int(round(T / DT))
    log = {k: [] for k in ("t", "X", "X_c", "e", "rho", "D_hat", "tau")}
    for i in range(n + 1):
        t = i * DT
        obs = Observation(t=t, q_theta=y[:4].copy(), q_theta_dot=y[4:].copy(), wrist_force=np.zeros(2))
        tau = ctrl.compute(obs, reference(t))
        st = ctrl.state()
        log["t"].append(t)
        log["X"].append(plug_pose(plant_params, y[:4]))
        log["X_c"].append(ctrl.X_c.copy())
        log["e"].append(st["e"])
        log["rho"].append(st["rho"])
        log["D_hat"].append(st["D_hat"])
        log["tau"].append(tau)
        if i == n:
            break
        for _ in range(SUBSTEPS):
            k1 = rhs(plant_params, y, tau, D_ext)
            k2 = rhs(plant_params, y + 0.5 * h * k1, tau, D_ext)
            k3 = rhs(plant_params, y + 0.5 * h * k2, tau, D_ext)
            k4 = rhs(plant_params, y + h * k3, tau, D_ext)
            y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    out = {k: np.array(v) for k, v in log.items()}
    out["violations"] = np.array(ctrl.funnel_violations)
    return out


def approach_reference(t: float) -> Reference:
    """Free-space stage-1 quintic from the initial pose to X_GOAL (impedance off)."""
    X_d, X_d_dot, X_d_ddot = quintic(plug_pose(TABLE1, Q0), X_GOAL, T_APPROACH, t)
    return Reference(
        X_d=X_d,
        X_d_dot=X_d_dot,
        X_d_ddot=X_d_ddot,
        F_yd=0.0,
        axis=np.array([0.0, 0.0, -1.0, 0.0]),
        impedance="off",
        holding=True,
        stage_index=0,
    )


def hold_reference(t: float) -> Reference:
    """Hold the initial pose (regulation), for the estimator test."""
    ref = approach_reference(0.0)
    ref.X_d_dot = np.zeros(4)
    ref.X_d_ddot = np.zeros(4)
    return ref


@pytest.fixture(scope="module")
def nominal_run():
    return simulate(T_APPROACH + 1.0, approach_reference)


@pytest.mark.slow
def test_error_stays_inside_funnel(nominal_run):
    z = np.abs(nominal_run["e"]) / nominal_run["rho"]
    assert int(nominal_run["violations"]) == 0
    assert z.max() < FUNNEL_TOL, f"max |e/rho| = {z.max():.3g}"


@pytest.mark.slow
def test_final_error_small(nominal_run):
    e_final = np.abs(nominal_run["X"][-1] - X_GOAL)
    assert e_final.max() < FINAL_ERROR_TOL, f"final |X - X_d| = {e_final}"
    i5 = int(round(T_APPROACH / DT))
    assert np.abs(nominal_run["X"][i5] - X_GOAL).max() < FINAL_ERROR_TOL


@pytest.mark.slow
def test_torque_within_limit(nominal_run):
    assert np.abs(nominal_run["tau"]).max() <= TAU_LIMIT + 1e-9


def test_deterministic():
    a = simulate(0.5, approach_reference)
    b = simulate(0.5, approach_reference)
    for key in a:
        assert a[key].tobytes() == b[key].tobytes(), key


@pytest.mark.slow
def test_estimator_converges_to_constant_disturbance():
    D_ext = np.array([2.0, 5.0, -9.5, 1.0])  # [N·m, N, N, N·m]
    run = simulate(ESTIMATOR_SETTLE + 0.5, hold_reference, D_ext=D_ext)
    late = run["t"] >= ESTIMATOR_SETTLE
    err = np.abs(run["D_hat"][late] - D_ext).max(axis=0)
    assert np.all(err < ESTIMATOR_REL_TOL * np.abs(D_ext)), f"|D_hat - D| = {err}"
    assert int(run["violations"]) == 0


def test_funnel_restarts_at_stage_switch():
    ctrl = PPCController(params=TABLE1, dt=DT)
    obs = Observation(t=0.0, q_theta=Q0.copy(), q_theta_dot=np.zeros(4), wrist_force=np.zeros(2))
    ref = approach_reference(0.0)
    ref.X_d = ref.X_d + np.array([0.0, 0.3, 0.0, 0.0])  # 0.3 m step: rho0 = 2 * 0.3
    ctrl.compute(obs, ref)
    assert ctrl.rho[1] == pytest.approx(0.6)
    obs.t = 1.0
    ctrl.compute(obs, ref)
    assert ctrl.rho[1] < 0.6
    ref.stage_index = 1
    ctrl.compute(obs, ref)
    assert ctrl.rho[1] == pytest.approx(0.6) and ctrl.funnel_restarts == 2


def test_law_uses_only_the_inertia():
    """Ref. [20]'s estimator needs only the inertia: with the model's biases c_theta and c_X (Liu & Chen 2023,
    eq. 3, 9) replaced by NaN after every model evaluation, the torques stay finite and bit-for-bit the same."""

    class BiasFree(PPCController):
        def law(self, obs, ref, kin):
            kin.c_theta[:] = np.nan
            kin.c_X[:] = np.nan
            return super().law(obs, ref, kin)

    clean = simulate(INERTIA_RUN, approach_reference)
    blind = simulate(INERTIA_RUN, approach_reference, controller=BiasFree(params=TABLE1, dt=DT, tau_limit=TAU_LIMIT))
    assert np.all(np.isfinite(blind["tau"]))
    np.testing.assert_array_equal(blind["tau"], clean["tau"])


#: Relative error of the barrier slope a vs central differences of g [-]: step 1e-6 gives O(1e-9).
BARRIER_FD_TOL = 1e-6
#: Slope across the barrier knee by a +-1e-6 difference [-]: g'' jumps there, so O(1e-6 g'' / a).
KNEE_SLOPE_TOL = 1e-3
#: Feed-forward run length [s]: 1 s = 20 tracking time constants after the 10 N step.
FF_RUN = 1.0
#: Relative error of D_hat vs the 10 N feed-forward after FF_RUN [-]: the admittance has settled
#: (time constant ~20 ms), the robot is at rest, so only round-off remains.
FF_ESTIMATE_TOL = 1e-6


def test_barrier_slope_and_knee():
    """a = g' (finite differences), the continuation beyond z_s is C1, and g is increasing."""
    z = np.linspace(-0.95, 0.95, 39)
    h = 1e-6
    _, a = barrier(z)
    fd = (barrier(z + h)[0] - barrier(z - h)[0]) / (2 * h)
    np.testing.assert_allclose(a, fd, rtol=BARRIER_FD_TOL)
    ctrl = PPCController(params=TABLE1, dt=DT)
    assert 0.0 < ctrl.z_s < ctrl.z_max
    g_lo, a_lo = ctrl._shaped_barrier(np.array([ctrl.z_s - h]))
    g_hi, a_hi = ctrl._shaped_barrier(np.array([ctrl.z_s + h]))
    assert (g_hi[0] - g_lo[0]) / (2 * h) == pytest.approx(ctrl.a_max, rel=KNEE_SLOPE_TOL)
    assert a_hi[0] == pytest.approx(ctrl.a_max) and a_lo[0] == pytest.approx(ctrl.a_max, rel=KNEE_SLOPE_TOL)
    assert np.all(np.diff(ctrl._shaped_barrier(np.linspace(-0.999, 0.999, 201))[0]) > 0)


def test_force_feedforward_is_absorbed():
    """force_feedforward adds n F_yd; the estimator absorbs it, so X still settles on X_c."""

    def ref(t: float) -> Reference:
        r = hold_reference(t)
        r.impedance, r.F_yd = "virtual", 10.0
        return r

    ctrl = PPCController(params=TABLE1, dt=DT, tau_limit=TAU_LIMIT, force_feedforward=True)
    run = simulate(FF_RUN, ref, controller=ctrl)
    assert int(run["violations"]) == 0
    assert np.abs(run["X"][-1] - run["X_c"][-1]).max() < FINAL_ERROR_TOL
    np.testing.assert_allclose(run["D_hat"][-1] @ ref(0.0).axis, 10.0, rtol=FF_ESTIMATE_TOL)
