"""Calibrating the hole fixture's friction with an ideal test servo.

The rig is the scene itself, edited with MjSpec: the carrier is welded to the world (its joints
deleted), the arm is frozen in the pose that aligns the plug with the hole axis (arm joints deleted,
link orientations set by closed-form IK), and the plug gets one prismatic joint ``drive`` along its
own axis (= the hole axis, positive into the hole; q = 0 puts the tip at the mouth). Two actuators
act on it: ``servo``, a stiff integrated-velocity servo (kp = 1e5 N/m, critically damped for the
1 kg plug), and ``push``, a pure force (motor) for the static tests. Nothing here is a robot
controller: the servo force is the resistance the hole opposes, m*a aside.

The plug, pads, clamps, contact parameters, options (RK4, elliptic, impratio) are the scene's.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..sim.friction import FULL_ENGAGEMENT_DEPTH_M, FixtureIndex, FrictionFixture, FrictionProfile, axial_contact_force
from ..sim.mjcf import build_spec

__all__ = [
    "CASES",
    "PERTURBATIONS",
    "Case",
    "Perturbation",
    "Rig",
    "aligned_arm_angles",
    "bar_failures",
    "build_rig",
    "calibrate",
    "sensitivity",
]

SERVO_KP = 1.0e5  # [N/m] servo stiffness: 9.5 N of friction lags the reference by 0.095 mm
PLUG_MASS = 1.0  # [kg] only used to make the servo critically damped
SERVO_KV = 2.0 * math.sqrt(SERVO_KP * PLUG_MASS)  # [N s/m]
START_DEPTH_M = -0.02  # tip 20 mm above the mouth before insertion
SETTLE_S = 0.3  # pads close onto their soft stop / onto the plug
CREEP_HOLD_S = 1.0  # hold at 90 % of the static limit; creep averaged over its second half
CREEP_FRACTION = 0.9
RAMP_TO_HOLD_S = 0.3
BREAKAWAY_RAMP_N_S = 2.0  # slow ramp: the detection lag adds ~ sqrt(2 m v_b r) = 0.06 N
BREAKAWAY_MAX_FACTOR = 1.3  # give up the ramp at 130 % of the target
ENTRY_SPEED_M_S = 0.01  # Liu & Chen 2023, 5.1: insertion at 0.01 m/s
EXTRACTION_START_DEPTH_M = 0.05  # Liu & Chen 2023, 5.3: the plug starts with its tip at y = -0.05
FLOOR_MARGIN_M = 0.005  # stop this far above the hole floor (depth 0.1 m)
MAX_DT_S = 0.01  # [s] a physics dt above this is a typo (the scene runs at 1 ms)


@dataclass(frozen=True)
class Case:
    """One calibration scenario: a profile driven at a constant speed [m/s]."""

    name: str
    profile: FrictionProfile
    speed_m_s: float


CASES: tuple[Case, ...] = (
    Case("5.1", FrictionProfile("constant", kinetic_n=9.5), 0.01),
    Case("5.2", FrictionProfile("jump", kinetic_n=9.5, jump_depth_m=0.041, jump_n=19.5), 0.02),
    Case("5.3", FrictionProfile("extraction", kinetic_n=9.5, static_n=18.5, slope_n_per_m=100.0), 0.02),
)


def aligned_arm_angles(model_or_spec_dims: dict, depth: float) -> tuple[float, float, float]:
    """theta1..3 [rad] (theta0 = 0, carrier at the origin) putting the plug on the hole axis with its
    tip ``depth`` [m] below the mouth, plug pointing along the hole axis (carrier -y).

    Closed-form two-link IK for the wrist (link 3 origin) plus theta1 + theta2 + theta3 = pi.
    Angles turn clockwise (hinges about -z), a link at absolute angle phi points along (sin, cos).
    """
    L1, L2, L3t = model_or_spec_dims["L1"], model_or_spec_dims["L2"], model_or_spec_dims["L3t"]
    mx, my = model_or_spec_dims["mouth"]
    o1x, o1y = model_or_spec_dims["o1"]
    px, py = mx - o1x, my - depth + L3t - o1y
    c2 = (px * px + py * py - L1 * L1 - L2 * L2) / (2 * L1 * L2)
    if abs(c2) > 1:
        raise ValueError("hole out of reach")
    t2 = math.acos(c2)  # elbow as in the paper's initial pose (theta2 > 0)
    t1 = math.atan2(px, py) - math.atan2(L2 * math.sin(t2), L1 + L2 * math.cos(t2))
    return t1, t2, math.pi - t1 - t2


def arm_dims(spec: mujoco.MjSpec) -> dict:
    """Link lengths and the hole mouth in the carrier frame, read from the spec [m]."""
    L1 = float(spec.body("link2").pos[1])
    L2 = float(spec.body("link3").pos[1])
    L3t = float(spec.body("plug").pos[1]) + float(spec.site("plug_tip").pos[1])
    hole = spec.body("hole").pos
    mouth = spec.site("hole_mouth").pos
    o1 = spec.body("link1").pos
    return {"L1": L1, "L2": L2, "L3t": L3t, "mouth": (hole[0] + mouth[0], hole[1] + mouth[1]), "o1": (o1[0], o1[1])}


def _zquat(theta: float) -> list[float]:
    """Quaternion of a turn by theta [rad] about -z (the hinges' axis)."""
    return [math.cos(theta / 2), 0.0, 0.0, -math.sin(theta / 2)]


def build_rig(
    dt: float = 0.001, spec_edit: Callable[[mujoco.MjSpec], None] | None = None
) -> tuple[mujoco.MjModel, np.ndarray]:
    """The calibration rig (see the module docstring), physics timestep ``dt`` [s].

    ``spec_edit`` may modify the scene spec first (parameter studies). Returns the model and the
    clamp ctrl (soft-stop positions [m]) of the scene's first keyframe.
    """
    spec = build_spec("insertion")
    if spec_edit is not None:
        spec_edit(spec)
    spec.option.timestep = dt
    key_ctrl = np.array(spec.keys[0].ctrl, dtype=float)
    names = [a.name for a in spec.actuators]
    clamp_ctrl = key_ctrl[[names.index("clamp_left"), names.index("clamp_right")]]
    th = aligned_arm_angles(arm_dims(spec), depth=0.0)
    for k in list(spec.keys):
        spec.delete(k)
    for s in list(spec.sensors):
        if s.name.startswith("theta") or s.name == "system_com_vel":
            spec.delete(s)
    for a in ("tau0", "tau1", "tau2", "tau3"):
        spec.delete(spec.actuator(a))
    for j in ("carrier_x", "carrier_y", "theta0", "theta1", "theta2", "theta3"):
        spec.delete(spec.joint(j))
    for name, t in zip(("link1", "link2", "link3"), th):
        spec.body(name).quat = _zquat(t)
    spec.body("plug").add_joint(name="drive", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    servo = spec.add_actuator(name="servo", target="drive", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    servo.set_to_intvelocity(kp=SERVO_KP, kv=SERVO_KV)
    push = spec.add_actuator(name="push", target="drive", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    push.set_to_motor()
    return spec.compile(), clamp_ctrl


class Rig:
    """The rig's model/data plus the fixture; ids resolved once here."""

    def __init__(
        self, dt: float, profile: FrictionProfile, spec_edit: Callable[[mujoco.MjSpec], None] | None = None
    ) -> None:
        self.model, self.clamp_ctrl = build_rig(dt, spec_edit)
        m = self.model
        self.data = mujoco.MjData(m)
        self.dt = dt
        self.ix = FixtureIndex.build(m)
        A = mujoco.mjtObj.mjOBJ_ACTUATOR
        self.act_servo = mujoco.mj_name2id(m, A, "servo")
        self.act_push = mujoco.mj_name2id(m, A, "push")
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "drive")
        self.qadr, self.dadr = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
        self.act_adr = int(m.actuator_actadr[self.act_servo])
        self._servo_gain = m.actuator_gainprm[self.act_servo].copy()
        self._servo_bias = m.actuator_biasprm[self.act_servo].copy()
        self.fixture = FrictionFixture(m, self.ix, profile, open_stop_m=self.clamp_ctrl)
        self.rows: list[tuple] = []
        self.mode = "servo"

    # drive modes -------------------------------------------------------------------------------
    def servo_force(self) -> float:
        """Force the active drive applies along the drive axis (+ into the hole) [N]."""
        d = self.data
        return float(d.actuator_force[self.act_servo] + d.actuator_force[self.act_push])

    def to_force_mode(self) -> float:
        f = self.servo_force()
        self.model.actuator_gainprm[self.act_servo] = 0.0
        self.model.actuator_biasprm[self.act_servo] = 0.0
        self.data.ctrl[self.act_servo] = 0.0
        self.data.ctrl[self.act_push] = f
        self.mode = "force"
        return f

    def to_servo_mode(self) -> None:
        f = float(self.data.ctrl[self.act_push])
        self.model.actuator_gainprm[self.act_servo] = self._servo_gain
        self.model.actuator_biasprm[self.act_servo] = self._servo_bias
        # continuous force: kp (act - q) - kv qdot = f
        self.data.act[self.act_adr] = self.data.qpos[self.qadr] + (f + SERVO_KV * self.data.qvel[self.dadr]) / SERVO_KP
        self.data.ctrl[self.act_push] = 0.0
        self.mode = "servo"

    # stepping ----------------------------------------------------------------------------------
    def place(self, depth: float) -> None:
        """Put the plug tip at ``depth`` [m], at rest, servo holding there; then forward."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[self.qadr] = depth
        d.act[self.act_adr] = depth
        d.ctrl[self.ix.act_clamp] = self.clamp_ctrl
        mujoco.mj_forward(self.model, d)

    def step(self, tag: str) -> tuple:
        m, d = self.model, self.data
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)  # derived quantities (forces, sensors) of the new state
        st = self.fixture.update(d, d.time)
        # t, depth, servo force, axial contact force, target, slip speed, tag, events, engaged
        row = (
            d.time,
            st.depth_m,
            self.servo_force(),
            axial_contact_force(m, d, self.ix),
            st.target_n,
            st.slip_speed_m_s,
            tag,
            tuple(st.events),
            st.engaged,
        )
        self.rows.append(row)
        return row

    def run_servo(self, v: float, tag: str, until) -> None:
        """Servo at speed v [m/s] (+ into the hole) until ``until(row)`` is true."""
        self.data.ctrl[self.act_servo] = v
        while True:
            row = self.step(tag)
            if until(row):
                return

    def static_test(self, target: float, direction: float, tag: str) -> dict:
        """From a stuck plug: ramp to 90 % of target and hold (creep), then ramp to breakaway.

        ``direction`` is +1 pushing in, -1 pulling out. Returns breakaway [N] (applied force when
        the fixture reports breakaway) and creep [mm/s] (mean slip speed over the hold's 2nd half).
        """
        f0 = self.to_force_mode() * direction
        hold = CREEP_FRACTION * target
        n_ramp, n_hold = round(RAMP_TO_HOLD_S / self.dt), round(CREEP_HOLD_S / self.dt)
        push = self.act_push
        for k in range(n_ramp):
            self.data.ctrl[push] = direction * (f0 + (hold - f0) * (k + 1) / n_ramp)
            self.step(tag + " ramp")
        depths = []
        for _ in range(n_hold):
            depths.append(self.step(tag + " hold")[1])
        half = len(depths) // 2
        creep = abs(depths[-1] - depths[half]) / ((len(depths) - 1 - half) * self.dt) * 1e3
        f, breakaway = hold, math.nan
        while f < BREAKAWAY_MAX_FACTOR * target:
            f += BREAKAWAY_RAMP_N_S * self.dt
            self.data.ctrl[push] = direction * f
            row = self.step(tag + " breakaway")
            if "breakaway" in row[7]:
                breakaway = f
                break
        self.to_servo_mode()
        return {"target_n": target, "breakaway_n": breakaway, "creep_mm_s": creep}


def _segment(rows, name: str, tag: str, lo: float, hi: float, sign: float, depth_key=None) -> dict:
    """Mean resistance over rows tagged ``tag`` with lo <= x <= hi (x = depth, or withdrawn length)."""
    sel = [r for r in rows if r[6] == tag and lo <= (depth_key(r) if depth_key else r[1]) <= hi]
    if len(sel) < 10:  # the run did not get there (e.g. the plug slid through a failed hold)
        return {"name": name, "target_n": math.nan, "measured_n": math.nan, "ripple_std_n": math.nan}
    f = sign * np.array([r[2] for r in sel])
    tgt = np.array([r[4] for r in sel])
    return {
        "name": name,
        "target_n": float(tgt.mean()),
        "measured_n": float(f.mean()),
        "ripple_std_n": float(np.std(f - tgt)),
    }


def _run_case(case: Case, dt: float, spec_edit=None) -> tuple[list[dict], list[dict], float | None, list]:
    p, v = case.profile, case.speed_m_s
    rig = Rig(dt, p, spec_edit)
    segs, stat, entry = [], [], None
    floor = 0.1 - FLOOR_MARGIN_M
    if p.kind in ("none", "constant", "jump"):
        rig.place(START_DEPTH_M)
        rig.run_servo(0.0, "settle", lambda r: r[0] >= SETTLE_S)
        rig.fixture.reset(rig.data)
        if p.kind == "jump":
            rig.run_servo(v, "in", lambda r: "friction jump" in r[7])
            rig.run_servo(0.0, "stop", lambda r: abs(r[5]) < 1e-4 and r[0] > 0)
            stat.append({"name": f"{case.name} jump static", **rig.static_test(p.jump_n, +1.0, "jump")})
            rig.run_servo(v, "in jumped", lambda r: r[1] >= floor)
            segs.append(_segment(rig.rows, f"{case.name} kinetic", "in", 0.02, p.jump_depth_m - 0.003, 1.0))
            segs.append(_segment(rig.rows, f"{case.name} jump kinetic", "in jumped", p.jump_depth_m + 0.01, floor, 1.0))
        else:
            rig.run_servo(v, "in", lambda r: r[1] >= floor)
            segs.append(_segment(rig.rows, f"{case.name} kinetic", "in", 0.02, floor, 1.0))
        ins = [r for r in rig.rows if r[6] == "in" and r[1] >= 0.0]
        entry = max(r[2] for r in ins)
    else:  # extraction
        d0 = EXTRACTION_START_DEPTH_M
        rig.place(d0)
        rig.run_servo(0.0, "settle", lambda r: r[0] >= SETTLE_S)
        rig.fixture.reset(rig.data)
        stat.append({"name": f"{case.name} static", **rig.static_test(p.static_n, -1.0, "static")})
        rig.run_servo(-v, "out", lambda r: r[1] <= START_DEPTH_M)
        s_out = max((d0 - r[1] for r in rig.rows if r[6] == "out" and r[4] > 0), default=0.0)
        segs.append(
            _segment(
                rig.rows,
                f"{case.name} kinetic 9.5+100s",
                "out",
                0.003,
                d0 - FULL_ENGAGEMENT_DEPTH_M,
                -1.0,
                depth_key=lambda r: d0 - r[1],
            )
        )
        segs.append(
            _segment(
                rig.rows,
                f"{case.name} out",
                "out",
                s_out + 0.003,
                d0 - START_DEPTH_M,
                -1.0,
                depth_key=lambda r: d0 - r[1],
            )
        )
    return segs, stat, entry, rig.rows


def calibrate(
    profile_cases: Iterable[Case] = CASES,
    dt_list: Sequence[float] = (0.0005, 0.001),
    out_dir: str | Path = ".",
    plot: bool = True,
    spec_edit: Callable[[mujoco.MjSpec], None] | None = None,
    main_dt: float | None = None,
) -> dict:
    """Run every case at every physics dt [s]; write friction.json (and friction.png) in out_dir.

    The top-level ``segments``/``static``/``entry_peak_n`` are those of ``main_dt`` [s] (default: the
    largest dt), which ``dt_s`` names; ``per_dt`` holds one copy per dt, keyed by the dt in seconds as
    a string (``repr(float(dt))``).
    """
    dt_list = sorted({float(dt) for dt in dt_list} | ({float(main_dt)} if main_dt is not None else set()))
    bad = [dt for dt in dt_list if not (math.isfinite(dt) and 0.0 < dt <= MAX_DT_S)]
    if bad or not dt_list:
        raise ValueError(f"physics dt must be in (0, {MAX_DT_S}] s, got {bad or 'none'}")
    main_dt = max(dt_list) if main_dt is None else float(main_dt)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    per_dt, traces = {}, {}
    cases = list(profile_cases)
    for dt in dt_list:
        segs, stat, entry = [], [], None
        for c in cases:
            s, st, e, rows = _run_case(c, dt, spec_edit)
            segs += s
            stat += st
            if e is not None and entry is None and abs(c.speed_m_s - ENTRY_SPEED_M_S) < 1e-12:
                entry = e
            traces[(c.name, dt)] = rows
        per_dt[repr(float(dt))] = {"segments": segs, "static": stat, "entry_peak_n": entry}
    main = per_dt[repr(main_dt)]
    out = {
        "dt_s": main_dt,
        "segments": main["segments"],
        "static": main["static"],
        "entry_peak_n": main["entry_peak_n"],
        "per_dt": per_dt,
    }
    (out_dir / "friction.json").write_text(json.dumps(out, indent=2))
    if plot:
        _plot(cases, dt_list, traces, out_dir / "friction.png")
    return out


TARGET_LABEL = "target 2μN while engaged"  # friction of the two pads, μ times their normal force each


def _plot(cases, dt_list, traces, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(cases), figsize=(5 * len(cases), 4), squeeze=False)
    for ax, c in zip(axes[0], cases):
        for dt, ls in zip(sorted(dt_list, reverse=True), ("-", "--", ":")):
            rows = [r for r in traces[(c.name, dt)] if r[6] not in ("settle",)]
            sign = -1.0 if c.profile.kind == "extraction" else 1.0
            dep = np.array([r[1] for r in rows]) * 1e3
            ax.plot(dep, sign * np.array([r[2] for r in rows]), ls, lw=1, label=f"servo force, dt={dt * 1e3:g} ms")
        target = [r[4] if r[8] else math.nan for r in rows]  # the target line starts where contact starts
        ax.plot(dep, target, "k:", lw=1.5, label=TARGET_LABEL)
        ax.set_xlabel("plug-tip depth [mm]")
        ax.set_ylabel("resistance [N]")
        ax.set_title(f"{c.name} {c.profile.kind} at {c.speed_m_s * 1e3:g} mm/s")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def scenario_speed(scenario) -> float:
    """The plug speed the scenario asks in its contact stages [m/s] (largest |y_d rate|)."""
    speeds = []
    for s in scenario.stages:
        if s.contact and s.X_d.kind == "points" and len(s.X_d.points) > 1:
            (t0, *a), (t1, *b) = s.X_d.points[0], s.X_d.points[-1]
            speeds.append(abs((b[2] - a[2]) / (t1 - t0)))
    if not speeds or max(speeds) == 0.0:
        raise ValueError(f"{scenario.source}: no contact stage with a moving y_d to take a calibration speed from")
    return max(speeds)


def calibrate_scenario(scenario, out_dir: str | Path, dt_list: Sequence[float] = ()) -> dict:
    """`spacerobot-mj friction SCENARIO [--dt DT ...]`: the scenario's friction profile at its own speed,
    at the scenario's physics dt (``[physics] dt_s``, the top-level figures) and at every dt of
    ``dt_list`` [s]."""
    profile = FrictionProfile.from_dict(scenario.friction)
    if profile.kind == "none":
        raise ValueError(f"{scenario.source}: friction.kind is 'none': nothing to calibrate")
    case = Case(scenario.name, profile, scenario_speed(scenario))
    return calibrate((case,), dt_list, out_dir, main_dt=scenario.physics_dt_s)


def summary_lines(result: dict) -> list[str]:
    """Human-readable lines of a friction.json result (segments, static tests, entry peak), per dt
    when it holds more than one."""
    per_dt = result.get("per_dt", {})
    if len(per_dt) > 1:
        lines = []
        for k in sorted(per_dt, key=float):
            main = " (top level)" if float(k) == result.get("dt_s") else ""
            lines.append(f"dt {float(k) * 1e3:g} ms{main}")
            lines += ["  " + line for line in summary_lines(per_dt[k])]
        return lines
    lines = [
        f"kinetic {s['name']:<28} target {s['target_n']:7.3f} N  measured {s['measured_n']:7.3f} N  "
        f"ripple {s['ripple_std_n']:.2e} N"
        for s in result["segments"]
    ]
    lines += [
        f"static  {s['name']:<28} target {s['target_n']:7.3f} N  breakaway {s['breakaway_n']:7.3f} N  "
        f"creep {s['creep_mm_s']:.3f} mm/s"
        for s in result["static"]
    ]
    if result.get("entry_peak_n") is not None:
        lines.append(f"entry peak {result['entry_peak_n']:.2f} N")
    return lines


# -- sensitivity to the pads' contact parameters ---------------------------------------------------
PAD_GEOMS = ("pad_left", "pad_right")
CLAMP_ACTUATORS = ("clamp_left", "clamp_right")
BAR_REL = 0.02  # the bar: kinetic and breakaway within +-2 % of target
BAR_RIPPLE_N = 0.1  # [N] the bar: ripple std of a kinetic segment
BAR_CREEP_MM_S = 0.1  # [mm/s] the bar: creep under the 90 % hold


@dataclass(frozen=True)
class Perturbation:
    """A change of the pads' contact from the bundled MJCF (None: as bundled)."""

    name: str
    solref_s: float | None = None
    """Pad solref time constant [s] (bundled 0.02)."""
    solimp_width_m: float | None = None
    """Pad solimp width [m] (bundled 0.0002)."""
    solimp_d: tuple[float, float] | None = None
    """Pad solimp dmin, dmax [-] (bundled 0.95, 0.99)."""
    impratio: float | None = None
    """Scene impratio [-] (bundled 100)."""
    clamp_scale: float | None = None
    """Factor on the clamp servos' stiffness and damping [-] (gainprm[0], biasprm[1:3])."""

    def edit(self, spec: mujoco.MjSpec) -> None:
        for g in PAD_GEOMS:
            geom = spec.geom(g)
            if self.solref_s is not None:
                geom.solref = [self.solref_s, float(geom.solref[1])]
            imp = list(geom.solimp)
            if self.solimp_width_m is not None:
                imp[2] = self.solimp_width_m
            if self.solimp_d is not None:
                imp[0], imp[1] = self.solimp_d
            geom.solimp = imp
        if self.impratio is not None:
            spec.option.impratio = self.impratio
        if self.clamp_scale is not None:
            for a in CLAMP_ACTUATORS:
                act = spec.actuator(a)
                gain, bias = list(act.gainprm), list(act.biasprm)
                gain[0] *= self.clamp_scale
                bias[1] *= self.clamp_scale
                bias[2] *= self.clamp_scale
                act.gainprm, act.biasprm = gain, bias


PERTURBATIONS: tuple[Perturbation, ...] = (
    Perturbation("bundled"),
    Perturbation("solref 0.01 s", solref_s=0.01),
    Perturbation("solref 0.03 s", solref_s=0.03),
    Perturbation("solimp width 1 mm", solimp_width_m=0.001),
    Perturbation("solimp d 0.9/0.95", solimp_d=(0.9, 0.95)),
    Perturbation("impratio 10", impratio=10.0),
    Perturbation("clamp x0.5", clamp_scale=0.5),
    Perturbation("clamp x2", clamp_scale=2.0),
    Perturbation("soft corner", solref_s=0.03, solimp_width_m=0.001, impratio=10.0, clamp_scale=0.5),
    Perturbation("stiff corner", solref_s=0.01, solimp_width_m=0.001, impratio=10.0, clamp_scale=2.0),
)
"""One parameter at a time across the bar's ranges (solref 0.01-0.03 s, solimp width 0.2-1 mm, impratio
10-100, clamp stiffness x0.5-2), a softer solimp, and the two corners of the ranges."""


def _perturbed(p: Perturbation, dt: float) -> dict:
    return calibrate(CASES, (dt,), _tmpdir(), plot=False, spec_edit=p.edit)


def _tmpdir() -> str:
    import tempfile

    return tempfile.mkdtemp(prefix="spacerobot-sensitivity-")


def bar_failures(result: dict) -> list[str]:
    """What in a calibrate() result misses the bar (empty: all on target)."""
    bad = []
    for s in result["segments"]:
        err = abs(s["measured_n"] - s["target_n"]) if s["target_n"] == 0 else abs(s["measured_n"] / s["target_n"] - 1)
        lim = 0.05 if s["target_n"] == 0 else BAR_REL  # [N] a 0 N target has no relative tolerance
        if not err <= lim or not s["ripple_std_n"] <= BAR_RIPPLE_N:
            bad.append(s["name"])
    for s in result["static"]:
        if not abs(s["breakaway_n"] / s["target_n"] - 1) <= BAR_REL or not s["creep_mm_s"] <= BAR_CREEP_MM_S:
            bad.append(s["name"])
    return bad


def sensitivity(
    out_dir: str | Path, perturbations: Sequence[Perturbation] = PERTURBATIONS, dt: float = 0.001, jobs: int = 1
) -> dict:
    """The three paper cases under every perturbation; writes sensitivity.json and sensitivity.md."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    ps = list(perturbations)
    if jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(jobs) as pool:
            results = list(pool.map(_perturbed, ps, [dt] * len(ps)))
    else:
        results = [_perturbed(p, dt) for p in ps]
    rows = [
        {"perturbation": dataclasses.asdict(p), **{k: r[k] for k in ("segments", "static", "entry_peak_n")},
         "fails": bar_failures(r)}
        for p, r in zip(ps, results)
    ]  # fmt: skip
    out = {"dt_s": dt, "rows": rows}
    (out_dir / "sensitivity.json").write_text(json.dumps(out, indent=2))
    (out_dir / "sensitivity.md").write_text("\n".join(sensitivity_table(out)) + "\n")
    return out


def sensitivity_table(result: dict) -> list[str]:
    """Markdown: one row per perturbation, one column per target (kinetic: error / ripple std;
    static: breakaway error / creep)."""
    first = result["rows"][0]
    segs = [s for s in first["segments"] if s["target_n"] > 0]
    cols = [f"{s['name']} ({s['target_n']:g} N)" for s in segs]
    cols += [f"{s['name']} ({s['target_n']:g} N)" for s in first["static"]]
    lines = [
        "| pads' contact | " + " | ".join(cols) + " | entry peak [N] | bar |",
        "|---" * (len(cols) + 3) + "|",
    ]
    for row in result["rows"]:
        by_name = {s["name"]: s for s in row["segments"]}
        cells = []
        for s0 in segs:
            s = by_name[s0["name"]]
            cells.append(f"{100 * (s['measured_n'] / s['target_n'] - 1):+.2f} % / {s['ripple_std_n']:.0e} N")
        for s in row["static"]:
            cells.append(f"{100 * (s['breakaway_n'] / s['target_n'] - 1):+.2f} % / {s['creep_mm_s']:.3f} mm/s")
        entry = row["entry_peak_n"]
        verdict = "met" if not row["fails"] else "missed: " + ", ".join(row["fails"])
        name = row["perturbation"]["name"]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {entry:.2f} | {verdict} |")
    return lines


# python -m spacerobot_mj.rigs.calibrate OUT: the three paper cases at both dt.
# python -m spacerobot_mj.rigs.calibrate sensitivity OUT [--jobs 2]: the sensitivity table.
if __name__ == "__main__":  # pragma: no cover
    import argparse
    import sys
    import time

    t0 = time.time()
    if sys.argv[1:2] == ["sensitivity"]:
        ap = argparse.ArgumentParser(prog="python -m spacerobot_mj.rigs.calibrate sensitivity")
        ap.add_argument("out")
        ap.add_argument("--jobs", type=int, default=1, help="processes (the CI machine has 2 cores)")
        ap.add_argument("--dt", type=float, default=0.001, help="physics dt [s]")
        a = ap.parse_args(sys.argv[2:])
        res = sensitivity(a.out, dt=a.dt, jobs=a.jobs)
        print("\n".join(sensitivity_table(res)))
        print(f"wrote {a.out}/sensitivity.json, {a.out}/sensitivity.md ({time.time() - t0:.1f} s)")
        sys.exit(0 if all(not r["fails"] for r in res["rows"]) else 1)
    res = calibrate(out_dir=sys.argv[1] if len(sys.argv) > 1 else ".")
    print("\n".join(summary_lines(res)))
    print(f"{time.time() - t0:.1f} s")
