"""PPC baseline: prescribed-performance impedance control, a *reconstruction* of ref. [20].

Liu & Chen 2023 (Aerospace 10, 466) compare their RBF controller with "the preset performance
control (PPC) method in the literature [20]" (Liu, Ai & Chen, Appl. Sci. 2022, 12, 5147), Tables
3-5 of Liu & Chen 2023. Only the abstract of ref. [20] is known: a filtered impedance model that
avoids acceleration signals, an uncertainty estimator that needs only the inertia matrix, a single
tuning parameter, and prescribed performance. **This module is not ref. [20]'s law**; it is our
reconstruction from standard pieces (docs/controllers.md, "ppc"). Its numbers
must not be reported as ref. [20]'s.

Funnel, per channel i, restarted whenever ``ref.stage_index`` changes (t measured from the restart)::

    rho_i(t) = (rho0_i - rho_inf_i) exp(-l t) + rho_inf_i,    rho0_i = max(f |e_i(t_restart)|, rho0_min_i)

Error on the impedance target, e = X - X_c (X_c set by the base class's admittance; using X_d would
put the compliance offset F_yd / K_Bt = 8e-4 m outside rho_inf = 5e-4 m), and its transform::

    z_i = e_i / rho_i,   eps_i = 0.5 ln((1 + z_i) / (1 - z_i)),   r_i = 1 / (1 - z_i²)

Model: only the inertia M_X = J^-T M_theta J^-1 (Liu & Chen 2023, eq. 3, 9). With the generalized
momentum P = M_X X_dot the task-space dynamics (Liu & Chen 2023, eq. 9, 28) read::

    P_dot = tau_X + D,     D = F_ext - c_X + M_X_dot X_dot + (model error)     (lumped, unknown)

Estimator, first-order filters k z_f_dot + z_f = z with the one constant k (no measured X_ddot)::

    D_hat = (P - P_f) / k - tau_X,f            ( = D / (k s + 1) )

discretised exactly for tau_X held over a period and P linear over it (ramp-invariant), so a
constant D is recovered exactly.

Law: a PD on the funnel error whose proportional term is the gradient g(z) = r eps of the barrier
V = 1/2 eps² in z (unbounded at the funnel wall)::

    e_ddot* = -K_P rho g(z) - K_D sqrt(a(z)) (e_dot - z rho_dot),    a(z) = g'(z) = r² (1 + 2 z eps)
    tau_X   = M_X (X_c_ddot + e_ddot*) + M_X_dot X_dot - D_hat

Near e = 0 this is the linear PD -K_P e - K_D e_dot. a(z) is the barrier's local stiffness
amplification; scaling the damping by sqrt(a) keeps the loop critically damped as it stiffens.
M_X_dot is the backward difference of M_X over one control period (still the inertia only).

Discrete-time safeguard (our addition, not from ref. [20]): a sampled loop cannot follow an
unbounded stiffness, so beyond |z| = z_s, where a(z_s) = a_max = (omega_max / omega)² with
omega_max = SAMPLED_RATE_LIMIT / dt, g is continued linearly with slope a_max (still increasing,
C1). eps is computed from z clipped to +-z_max, and every control step on which some |e_i| exceeds
z_max rho_i is counted in ``funnel_violations``.

Single tuning parameter k [s], the estimator's time constant. Every gain follows from it: the
tracking loop is BANDWIDTH_RATIO times slower than the estimator, omega = 1 / (BANDWIDTH_RATIO k),
K_P = omega² [1/s²], K_D = 2 omega [1/s] (critical damping), a_max as above. rho0_min, rho_inf, l
are the *specification* (what is prescribed), not gains.

No acceleration signal: X_c_ddot is a reference signal (the base class integrates the impedance
model, Liu & Chen 2023, eq. 6-7, as an admittance filter), and the estimator filters momentum.

Force feed-forward: the estimator is fed the law's own output (without the base class's n F_yd),
so a feed-forward enters D_hat and is cancelled within ~k. PPC tracks X_c, and the force comes
from the impedance offset of X_c, so ``force_feedforward`` has no steady-state effect on PPC.
(Fed the total torque instead, a 10 N feed-forward pushed the plug out of the funnel and the
saturated loop diverged in the analytic insertion run.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model.params import RobotParams
from .base import ImpedanceController, Kinematics
from .interface import Observation, Reference

__all__ = ["PPCController", "BANDWIDTH_RATIO", "SAMPLED_RATE_LIMIT", "barrier", "barrier_knee"]

#: Estimator time constant / tracking-loop time constant ratio [-]: a structural constant, not a
#: tuning knob. 5 keeps the estimator lag (k) well inside one tracking time constant.
BANDWIDTH_RATIO = 5.0
#: omega_max dt, the fastest local loop frequency the barrier may create per control period [-]:
#: 0.1 keeps a one-period delay's phase loss below 6 deg at the stiffest point.
SAMPLED_RATE_LIMIT = 0.1


def barrier(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """g(z) = r eps = atanh(z) / (1 - z²) and its slope a(z) = r² (1 + 2 z eps), |z| < 1 [-]."""
    r = 1.0 / (1.0 - z**2)
    eps = np.arctanh(z)
    return r * eps, r**2 * (1.0 + 2.0 * z * eps)


def barrier_knee(a_max: float) -> float:
    """z_s in [0, 1) with a(z_s) = a_max (a is increasing in |z|; a(0) = 1) [-]."""
    if a_max <= 1.0:
        return 0.0
    lo, hi = 0.0, 1.0 - 1e-12
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if barrier(np.array(mid))[1] < a_max:
            lo = mid
        else:
            hi = mid
    return lo


@dataclass
class PPCController(ImpedanceController):
    """Prescribed-performance impedance baseline, a reconstruction of ref. [20] of Liu & Chen 2023.

    Attributes:
        k: the single tuning parameter: filter/estimator time constant [s] (0.01; 0.02 left the
            funnel briefly at friction onset).
        rho_inf: steady funnel half-width per channel [rad, m, m, rad] (5e-4).
        l: funnel decay rate [1/s] (1.5).
        rho0_factor: f, initial half-width over the initial |error| at a restart [-] (2).
        rho0_min: smallest initial half-width per channel [rad, m, m, rad] (0.05).
        z_max: clip of the normalised error |e / rho| [-] (0.999; eps stays finite, r <= 500);
            beyond it a step counts as a funnel violation.
        tau_limit: joint torque limit the controller saturates its own command to, so that the
            estimator sees the torque actually applied [N·m] (None: no saturation).

    Derived (from k and dt): omega [rad/s], K_P [1/s²], K_D [1/s], a_max [-] (largest barrier
    stiffness amplification) and z_s [-] (where the barrier is continued linearly).
    """

    k: float = 0.01
    rho_inf: np.ndarray = field(default_factory=lambda: np.full(4, 5e-4))
    l: float = 1.5
    rho0_factor: float = 2.0
    rho0_min: np.ndarray = field(default_factory=lambda: np.full(4, 0.05))
    z_max: float = 0.999
    tau_limit: float | None = None
    name: str = "ppc"

    def __post_init__(self) -> None:
        super().__post_init__()
        self.rho_inf = np.broadcast_to(np.asarray(self.rho_inf, dtype=float), (4,)).copy()
        self.rho0_min = np.broadcast_to(np.asarray(self.rho0_min, dtype=float), (4,)).copy()
        if self.k <= 0.0 or self.l < 0.0:
            raise ValueError(f"need k > 0 [s] and l >= 0 [1/s]; got k={self.k}, l={self.l}")
        if np.any(self.rho_inf <= 0.0) or np.any(self.rho0_min <= self.rho_inf):
            raise ValueError("need 0 < rho_inf < rho0_min per channel")
        if not 0.0 < self.z_max < 1.0:
            raise ValueError(f"need 0 < z_max < 1; got {self.z_max}")
        self._reset_state()
        if self.dt is not None:
            self._derive_gains()

    def _derive_gains(self) -> None:
        """a_max and the barrier knee z_s from k and the control period dt."""
        assert self.dt is not None
        self.a_max = max((SAMPLED_RATE_LIMIT / self.dt / self.omega) ** 2, 1.0)
        self.z_s = min(barrier_knee(self.a_max), self.z_max)
        self._g_s, self._a_s = (float(v) for v in barrier(np.array(self.z_s)))

    # -- derived gains (all from k) ---------------------------------------------------------
    @property
    def omega(self) -> float:
        """Tracking-loop natural frequency 1 / (BANDWIDTH_RATIO k) [rad/s] (20 for k = 0.01 s)."""
        return 1.0 / (BANDWIDTH_RATIO * self.k)

    @property
    def K_P(self) -> float:
        """Proportional gain on the funnel error, omega² [1/s²] (400 for k = 0.01 s)."""
        return self.omega**2

    @property
    def K_D(self) -> float:
        """Damping gain, 2 omega (critical damping) [1/s] (40 for k = 0.01 s)."""
        return 2.0 * self.omega

    # -- state -------------------------------------------------------------------------------
    def _reset_state(self) -> None:
        self._stage: int | None = None
        self._t0 = 0.0
        self.rho0 = self.rho0_min.copy()
        self.rho = self.rho0_min.copy()
        self.rho_dot = np.zeros(4)
        self.e = np.zeros(4)
        self.eps = np.zeros(4)
        self.z = np.zeros(4)
        self.funnel_violations = 0
        self.funnel_restarts = 0
        # estimator: w = P - P_f, tau_f, D_hat, and what is needed for the next update
        self.w = np.zeros(4)
        self.P = np.zeros(4)
        self.P_f = np.zeros(4)
        self.tau_f = np.zeros(4)
        self.D_hat = np.zeros(4)
        self._tau_prev = np.zeros(4)
        self._P_prev: np.ndarray | None = None
        self._M_X_prev: np.ndarray | None = None
        self._holding: bool | None = None

    def reset(self, belief: RobotParams | None = None, dt: float | None = None) -> None:
        super().reset(belief, dt)
        self._derive_gains()
        self._reset_state()

    # -- pieces ------------------------------------------------------------------------------
    def _restart_funnel(self, t: float, e: np.ndarray) -> None:
        """New stage: rho0 = max(f |e|, rho0_min) so the error starts inside the funnel."""
        self._t0 = t
        self.rho0 = np.maximum(self.rho0_factor * np.abs(e), self.rho0_min)
        self.funnel_restarts += 1

    def _funnel(self, t: float) -> None:
        """rho(t) = (rho0 - rho_inf) exp(-l t) + rho_inf and rho_dot(t) of this stage [rad, m] (docs/controllers.md)."""
        decay = math.exp(-self.l * max(t - self._t0, 0.0))
        self.rho = (self.rho0 - self.rho_inf) * decay + self.rho_inf
        self.rho_dot = -self.l * (self.rho0 - self.rho_inf) * decay

    def _estimate(self, P: np.ndarray, jump: bool) -> None:
        """D_hat = (P - P_f)/k - tau_f, filters k z_f_dot + z_f = z, exact for ZOH tau (beta = e^-dt/k).

        w = P - P_f obeys w_dot = P_dot - w / k; its update uses the momentum increment over the
        last control period, so a constant lumped term is recovered exactly. ``jump``: M_X changed
        discontinuously (grasp switch), the increment is not physical and the update is skipped.
        """
        assert self.dt is not None
        if self._P_prev is not None and not jump:
            beta = math.exp(-self.dt / self.k)
            self.w = beta * self.w + (1.0 - beta) * self.k * (P - self._P_prev) / self.dt
            self.tau_f = beta * self.tau_f + (1.0 - beta) * self._tau_prev
            self.D_hat = self.w / self.k - self.tau_f
        self.P_f = P - self.w
        self._P_prev = P.copy()

    def _shaped_barrier(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """g, a of :func:`barrier` up to |z| = z_s, continued linearly (slope a_max) beyond [-]."""
        inner = np.abs(z) <= self.z_s
        g_in, a_in = barrier(np.where(inner, z, 0.0))
        g_out = np.sign(z) * (self._g_s + self._a_s * (np.abs(z) - self.z_s))
        return np.where(inner, g_in, g_out), np.where(inner, a_in, self._a_s)

    def law(self, obs: Observation, ref: Reference, kin: Kinematics) -> np.ndarray:
        jump = self._holding is not None and ref.holding != self._holding
        self._holding = ref.holding
        M_X = kin.M_X.copy()  # J^-T M_theta J^-1 (Liu & Chen 2023, eq. 3, 9), from the controller's TaskModel
        if self._M_X_prev is None or jump:
            M_X_dot = np.zeros((4, 4))
        else:
            M_X_dot = (M_X - self._M_X_prev) / self.dt
        self._M_X_prev = M_X

        self.P = M_X @ kin.X_dot
        self._estimate(self.P, jump)

        e = kin.X - self.X_c
        e_dot = kin.X_dot - self.X_c_dot
        if ref.stage_index != self._stage:
            self._stage = ref.stage_index
            self._restart_funnel(obs.t, e)
        self._funnel(obs.t)
        self.e = e
        z_raw = e / self.rho
        if np.any(np.abs(z_raw) > self.z_max):
            self.funnel_violations += 1
        z = np.clip(z_raw, -self.z_max, self.z_max)
        self.z = z
        self.eps = np.arctanh(z)  # = 0.5 ln((1 + z) / (1 - z))
        g, a = self._shaped_barrier(z)
        e_ddot = -self.K_P * self.rho * g - self.K_D * np.sqrt(a) * (e_dot - z * self.rho_dot)

        tau_X = M_X @ (self.X_c_ddot + e_ddot) + M_X_dot @ kin.X_dot - self.D_hat
        ff = ref.axis * ref.F_yd if (self.force_feedforward and ref.impedance != "off") else np.zeros(4)
        if self.tau_limit is not None:
            tau = np.clip(kin.J.T @ (tau_X + ff), -self.tau_limit, self.tau_limit)
            tau_X = np.linalg.solve(kin.J.T, tau) - ff
        self._tau_prev = tau_X  # the estimator's input: the law's output, feed-forward excluded
        return tau_X

    def state(self) -> dict[str, float | np.ndarray]:
        out = super().state()
        out.update(
            rho=self.rho.copy(),
            e=self.e.copy(),
            z=self.z.copy(),
            eps=self.eps.copy(),
            D_hat=self.D_hat.copy(),
            P=self.P.copy(),
            P_f=self.P_f.copy(),
            tau_f=self.tau_f.copy(),
            funnel_violations=float(self.funnel_violations),
            funnel_restarts=float(self.funnel_restarts),
        )
        return out
