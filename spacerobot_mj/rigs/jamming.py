"""Quasi-static jamming rig: the plug alone in a rigid two-wall clearance hole (docs/jamming.md).

The rig is a generated MJCF (:func:`rig_xml`): a box peg on three joints located at its tip centre
(``slide_x``, ``slide_z``, ``tilt``), so that ``qpos = (x_tip, z_tip, theta)`` [m, m, rad] and a
constant ``qfrc_applied = (F_x, -F_z, M)`` is exactly a wrench at the tip centre in the theory's
conventions (spacerobot_mj.rigs.jamming_theory): x towards wall A (+x), the hole axis along -z,
M > 0 increasing theta. Friction is MuJoCo's contact only (elliptic cone, no frictionloss).

Measurements, each compared with the theory by the tests and by docs/jamming.md:

- :func:`measure_two_point`: tilt servo, lateral preload onto wall A, lowered at 5 mm/s; the tip
  depth [m] at the first contact with wall B (Whitney 1982, sec. 3);
- :func:`bisect_boundary`: the slide/jam boundary Y* at a given X by bisection of a ramped, then held,
  tip wrench (Whitney 1982, sec. 4);
- :func:`measure_wedging`: squeeze, release to zero load, residual contact forces (Whitney 1982, sec. 5).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from ..sim.clearance import JAM_SOLIMP, JAM_SOLREF
from . import jamming_theory as th

__all__ = [
    "Boundary",
    "RigParams",
    "Rig",
    "Wedging",
    "rig_xml",
    "classify",
    "bisect_boundary",
    "measure_two_point",
    "measure_wedging",
]


@dataclass(frozen=True)
class RigParams:
    """The rig's physical and numerical parameters (defaults: docs/jamming.md, "Settings")."""

    d: float = 0.020  # peg width [m]
    length: float = 0.100  # peg length [m]
    mass: float = 0.5  # peg mass [kg]
    c: float = 0.01  # clearance ratio (D - d)/D [-]
    mu: float = 0.5  # Coulomb friction, both walls [-]
    wall_depth: float = 0.080  # wall length along the hole axis [m]
    timestep: float = 5e-4  # [s]
    solref: tuple[float, ...] = JAM_SOLREF  # contact time constant [s], damping ratio [-]: the robot's clearance hole's
    solimp: tuple[float, ...] = JAM_SOLIMP  # impedance d0, dwidth [-], width [m], mid, power: the same
    cone: str = "elliptic"  # "pyramidal" only for the negative control
    servo: bool = False  # add the tilt and depth servos of the two-point measurement

    @property
    def D(self) -> float:
        """Hole width [m]."""
        return th.hole_width(self.d, self.c)

    def validate(self) -> None:
        if not 0.0 < self.c < 0.5:
            raise ValueError(f"clearance ratio c = {self.c} must be in (0, 0.5)")
        if not self.mu > 0.0:
            raise ValueError(f"friction mu = {self.mu} must be > 0")


def rig_xml(p: RigParams) -> str:
    """MJCF of the rig (house MJCF order; zero gravity). Geoms: ``peg``, ``wall_a`` (+x), ``wall_b``."""
    r, h, w = p.d / 2, p.length / 2, 0.005
    I_tilt = p.mass * (p.d**2 + p.length**2) / 12  # box about the out-of-plane axis [kg·m^2]
    servo = (
        """
  <actuator>
    <position name="tilt_servo" joint="tilt" kp="50" kv="0.6"/>
    <position name="depth_servo" joint="slide_z" kp="10000" kv="100"/>
  </actuator>"""
        if p.servo
        else ""
    )
    return f"""<mujoco model="jamming_rig">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{p.timestep}" gravity="0 0 0" integrator="implicitfast" cone="{p.cone}" impratio="10"
          solver="Newton" tolerance="1e-10" iterations="100"/>
  <default>
    <geom condim="3" friction="{p.mu} 0.005 0.0001" solref="{p.solref[0]} {p.solref[1]}"
          solimp="{" ".join(str(v) for v in p.solimp)}"/>
    <joint damping="0" armature="0" frictionloss="0"/>
  </default>
  <worldbody>
    <site name="mouth" pos="0 0 0" size="0.001"/>
    <geom name="wall_a" type="box" size="{w} 0.02 {p.wall_depth / 2}" pos="{p.D / 2 + w} 0 {-p.wall_depth / 2}"/>
    <geom name="wall_b" type="box" size="{w} 0.02 {p.wall_depth / 2}" pos="{-p.D / 2 - w} 0 {-p.wall_depth / 2}"/>
    <body name="peg">
      <inertial pos="0 0 {h}" mass="{p.mass}" diaginertia="{I_tilt} {I_tilt} {I_tilt / 2}"/>
      <joint name="slide_x" type="slide" axis="1 0 0"/>
      <joint name="slide_z" type="slide" axis="0 0 1"/>
      <joint name="tilt" type="hinge" axis="0 -1 0"/>
      <geom name="peg" type="box" size="{r} 0.01 {h}" pos="0 0 {h}"/>
      <site name="tip" pos="0 0 0" size="0.001"/>
    </body>
  </worldbody>{servo}
  <sensor>
    <contact name="mouth_contact" geom1="wall_b" geom2="peg" data="found"/>
  </sensor>
</mujoco>
"""


class Rig:
    """A compiled rig and its ids (resolved once)."""

    def __init__(self, p: RigParams):
        p.validate()
        self.p = p
        self.model = mujoco.MjModel.from_xml_string(rig_xml(p))
        self.data = mujoco.MjData(self.model)
        g = lambda n: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, n)  # noqa: E731
        self.geom_peg, self.geom_a, self.geom_b = g("peg"), g("wall_a"), g("wall_b")
        self.sensor_mouth = int(self.model.sensor_adr[self.model.sensor("mouth_contact").id])
        self.ramp_steps = round(0.050 / p.timestep)  # 50 ms load ramp (docs/jamming.md)
        self._f6 = np.zeros(6)

    def place(self, l: float) -> float:
        """Put the peg at rest exactly in two-point contact at mouth-contact depth l [m]; returns theta [rad]."""
        p, d = self.p, self.data
        theta = th.tilt_at_depth(l, p.d, p.D)
        s, co = math.sin(theta), math.cos(theta)
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = (-p.D / 2 + l * s + p.d / 2 * co, -l * co + p.d / 2 * s, theta)
        mujoco.mj_forward(self.model, d)
        return theta

    def wall_normals(self) -> tuple[float, float]:
        """Summed normal contact forces [N] of wall A (tip) and wall B (mouth) on the peg."""
        m, d = self.model, self.data
        fa = fb = 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            pair = {int(con.geom1), int(con.geom2)}
            if self.geom_peg not in pair:
                continue
            mujoco.mj_contactForce(m, d, i, self._f6)
            if self.geom_a in pair:
                fa += float(self._f6[0])
            elif self.geom_b in pair:
                fb += float(self._f6[0])
        return fa, fb

    def ramp(self, start: np.ndarray, end: np.ndarray) -> None:
        """Ramp the applied tip wrench (F_x, -F_z, M) [N, N, N·m] linearly from start to end over 50 ms."""
        d = self.data
        for k in range(1, self.ramp_steps + 1):
            d.qfrc_applied[:] = start + (end - start) * (k / self.ramp_steps)
            mujoco.mj_step(self.model, d)


def classify(
    rig: Rig, l: float, X: float, Y: float, F_z: float = 1.0, hold: float = 0.5, slid_m: float = 5e-4
) -> float:
    """Axial travel [m] of the peg placed at depth l [m] under the tip wrench (X, Y) [-] at F_z [N]:
    ramped over 50 ms, then held for ``hold`` [s]; stops early once the travel after the ramp exceeds
    ``slid_m`` [m] (a slide). Travel is measured along the hole axis from the end of the ramp."""
    rig.place(l)
    r = rig.p.d / 2
    rig.ramp(np.zeros(3), np.array([X * F_z, -F_z, Y * r * F_z]))
    d = rig.data
    z0 = float(d.qpos[1])
    chunk = round(0.010 / rig.p.timestep)
    for _ in range(max(1, round(hold / rig.p.timestep / chunk))):
        mujoco.mj_step(rig.model, d, chunk)
        if z0 - float(d.qpos[1]) > slid_m:
            break
    return z0 - float(d.qpos[1])


@dataclass(frozen=True)
class Boundary:
    """A bisected boundary point: Y* [-] (NaN if the initial bracket did not bracket it)."""

    Y_star: float
    bracket_ok: bool


def bisect_boundary(
    rig: Rig, lam: float, X: float, tol: float = 1e-3, hold: float = 0.5, slid_m: float = 5e-4
) -> Boundary:
    """Bisect the slide/jam boundary Y* [-] at X [-] and lambda = l/(mu d) [-] to ``tol``·lambda.

    The bracket starts at Whitney's small-angle line +- lambda/2 (Whitney 1982, sec. 4) and is widened
    twice if its ends do not slide and jam; without a bracket Y* is NaN."""
    p = rig.p
    l = lam * p.mu * p.d
    mid = float(th.whitney_line(X, p.mu, lam))
    half = 0.5 * lam
    jams = lambda Y: classify(rig, l, X, Y, hold=hold, slid_m=slid_m) <= slid_m  # noqa: E731
    for _ in range(3):
        lo, hi = mid - half, mid + half
        if not jams(lo) and jams(hi):
            break
        half *= 2
    else:
        return Boundary(float("nan"), False)
    while hi - lo > tol * lam:
        Y = 0.5 * (lo + hi)
        if jams(Y):
            hi = Y
        else:
            lo = Y
    return Boundary(0.5 * (lo + hi), True)


def measure_two_point(
    rig_p: RigParams, theta0: float, speed: float = 5e-3, preload: float = 0.3
) -> tuple[float, float]:
    """(tip depth [m], tilt [rad]) at the first contact of wall B's mouth corner.

    Tilt servo at theta0 [rad], ``preload`` [N] pushing the tip onto wall A, lowered from its wall-A corner 0.5 mm
    inside the mouth at ``speed`` [m/s] by a stiff depth servo. The depth and tilt are those of the step in which MuJoCo
    first reports the wall-B contact (positions before the step, which is what collision saw)."""
    p = replace(rig_p, servo=True)
    if not 0.0 < theta0 < th.max_tilt(p.d, p.D):
        raise ValueError(f"tilt {theta0} rad outside (0, arccos(d/D) = {th.max_tilt(p.d, p.D):.4f}) rad")
    rig = Rig(p)
    m, d = rig.model, rig.data
    z_start = -5e-4 - p.d / 2 * math.sin(theta0)  # the tip's wall-A corner 0.5 mm inside the mouth
    d.qpos[:] = (p.D / 2 - p.d / 2 * math.cos(theta0) - 1e-6, z_start, theta0)
    d.ctrl[:] = (theta0, z_start)
    d.qfrc_applied[0] = preload
    found = rig.sensor_mouth
    limit = th.tip_depth(theta0, p.d, p.D) * 2 + 0.01
    q = d.qpos.copy()
    while -q[1] < limit:
        q[:] = d.qpos
        d.ctrl[1] = z_start - speed * d.time
        mujoco.mj_step(m, d)
        if d.sensordata[found] > 0:
            return float(-q[1]), float(q[2])
        if d.time > limit / speed + 1.0:
            break
    raise RuntimeError(f"no mouth contact down to {limit} m at tilt {theta0} rad")


@dataclass(frozen=True)
class Wedging:
    """Residual normal forces [N] (tip = wall A, mouth = wall B) at zero load and the drift [m]."""

    residual_normal_n: tuple[float, float]
    drift_m: float


def measure_wedging(rig: Rig, lam: float, squeeze: float = 0.1, wait: float = 0.3) -> Wedging:
    """Squeeze at X = 0, Y = 3 lambda + 1 for ``squeeze`` [s], ramp to zero load, wait ``wait`` [s]
    (Whitney 1982 sec. 5 wedging; docs/jamming.md). Drift: tip-centre motion during the wait [m]."""
    p = rig.p
    rig.place(lam * p.mu * p.d)
    load = np.array([0.0, -1.0, (3 * lam + 1) * p.d / 2])
    rig.ramp(np.zeros(3), load)
    mujoco.mj_step(rig.model, rig.data, round(squeeze / p.timestep))
    rig.ramp(load, np.zeros(3))
    q0 = rig.data.qpos[:2].copy()
    mujoco.mj_step(rig.model, rig.data, round(wait / p.timestep))
    mujoco.mj_forward(rig.model, rig.data)
    return Wedging(rig.wall_normals(), float(np.linalg.norm(rig.data.qpos[:2] - q0)))
