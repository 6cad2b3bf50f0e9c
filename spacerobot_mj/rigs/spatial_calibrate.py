"""Calibrating the spatial hole's friction with an ideal test servo (the planar rig of rigs/calibrate.py in 3-D).

The rig is the spatial scene itself, edited with MjSpec: the carrier is fixed to the world (its free joint
deleted), the arm frozen in the pose of the planar rig (yaw and wrist rolls 0, the pitch joints from
:func:`spacerobot_mj.rigs.calibrate.aligned_arm_angles`: the plug on the hole axis), and the plug gets a
prismatic joint ``drive`` along its own axis (positive into the hole, q = 0 puts the tip at the mouth) and a
free hinge ``roll`` about that axis: the DOF of the robot's wrist twist, without which noslip cannot act on
the pads' circumferential tangents (spacerobot_mj/sim/spatial_friction.py). The actuators ``servo`` (a stiff
integrated-velocity servo) and ``push`` (a force) are the planar rig's; :class:`SpatialRig` is its
:class:`~spacerobot_mj.rigs.calibrate.Rig` with this model and the n-pad fixture, and the measurement
(:func:`run_case`) is the planar one, case for case.

    python -m spacerobot_mj.rigs.spatial_calibrate OUT [--dt 0.001 0.0005] [--scenario FILE.toml ...]

runs the three paper cases (5.1 at 10 mm/s, 5.2 and 5.3 at 20 mm/s), or the friction profile and contact
speed of each given scenario file, and writes OUT/friction.json as ``spacerobot-mj friction`` does.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import mujoco
import numpy as np

from ..model.spatial_params import ARM_JOINTS, SPATIAL_TABLE1, SpatialRobotParams
from ..sim.friction import FULL_ENGAGEMENT_DEPTH_M, FrictionProfile
from ..sim.spatial_friction import SpatialFixtureIndex, SpatialFrictionFixture
from ..sim.spatial_model import ROBOT_ACTUATORS, build_spatial_spec
from .calibrate import (
    CASES,
    EXTRACTION_START_DEPTH_M,
    FLOOR_MARGIN_M,
    MAX_DT_S,
    SERVO_KP,
    SERVO_KV,
    SETTLE_S,
    START_DEPTH_M,
    Case,
    Rig,
    _segment,
    aligned_arm_angles,
    bar_failures,
    summary_lines,
)

__all__ = [
    "SpatialRig",
    "aligned_pitch_angles",
    "build_spatial_rig",
    "calibrate_spatial",
    "calibrate_spatial_scenario",
    "run_case",
]


def aligned_pitch_angles(p: SpatialRobotParams = SPATIAL_TABLE1, depth: float = 0.0) -> tuple[float, float, float]:
    """Shoulder, elbow and wrist pitch [rad] (yaw and rolls 0, carrier at rest) that put the plug on the hole axis,
    tip ``depth`` [m] below the mouth, pointing into the hole: the planar rig's closed-form IK."""
    dims = {
        "L1": p.links[2].pos[1],
        "L2": p.links[3].pos[1],
        "L3t": p.gripper[1] + p.tool_length,
        "mouth": (p.hole.mouth[0], p.hole.mouth[1]),
        "o1": (p.o1[0], p.o1[1]),
    }
    return aligned_arm_angles(dims, depth)


def build_spatial_rig(
    dt: float = 0.001, spec_edit: Callable[[mujoco.MjSpec], None] | None = None
) -> tuple[mujoco.MjModel, np.ndarray]:
    """The calibration rig (module docstring) at physics timestep ``dt`` [s]; returns the model and the clamps'
    open stop [m] (the scene keyframe's clamp ctrl)."""
    spec = build_spatial_spec("insertion")
    if spec_edit is not None:
        spec_edit(spec)
    spec.option.timestep = dt
    names = [a.name for a in spec.actuators]
    key_ctrl = np.array(spec.keys[0].ctrl, dtype=float)
    clamp_ctrl = key_ctrl[[i for i, n in enumerate(names) if n.startswith("clamp_")]]
    th = aligned_pitch_angles(depth=0.0)
    for k in list(spec.keys):
        spec.delete(k)
    joints = set(ARM_JOINTS)
    for s in list(spec.sensors):
        if s.name.removesuffix("_pos").removesuffix("_vel") in joints:
            spec.delete(s)
    for a in ROBOT_ACTUATORS:
        spec.delete(spec.actuator(a))
    for j in ("carrier_free", *ARM_JOINTS):
        spec.delete(spec.joint(j))
    for body, t in zip(("upper_arm", "forearm", "wrist_yoke"), th):
        spec.body(body).quat = [math.cos(t / 2), 0.0, 0.0, -math.sin(t / 2)]  # a turn by t about -z
    plug = spec.body("plug")
    plug.add_joint(name="drive", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
    plug.add_joint(name="roll", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 1, 0])
    servo = spec.add_actuator(name="servo", target="drive", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    servo.set_to_intvelocity(kp=SERVO_KP, kv=SERVO_KV)
    push = spec.add_actuator(name="push", target="drive", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    push.set_to_motor()
    return spec.compile(), clamp_ctrl


class SpatialRig(Rig):
    """The planar rig's drive modes, stepping and static test on the spatial rig and its n-pad fixture."""

    def __init__(
        self, dt: float, profile: FrictionProfile, spec_edit: Callable[[mujoco.MjSpec], None] | None = None
    ) -> None:
        self.model, self.clamp_ctrl = build_spatial_rig(dt, spec_edit)
        m = self.model
        self.data = mujoco.MjData(m)
        self.dt = dt
        self.ix = SpatialFixtureIndex.build(m)  # type: ignore[assignment]
        A = mujoco.mjtObj.mjOBJ_ACTUATOR
        self.act_servo = mujoco.mj_name2id(m, A, "servo")
        self.act_push = mujoco.mj_name2id(m, A, "push")
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "drive")
        self.qadr, self.dadr = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
        self.act_adr = int(m.actuator_actadr[self.act_servo])
        self._servo_gain = m.actuator_gainprm[self.act_servo].copy()
        self._servo_bias = m.actuator_biasprm[self.act_servo].copy()
        self.fixture = SpatialFrictionFixture(m, self.ix, profile, open_stop_m=self.clamp_ctrl)  # type: ignore[assignment]
        self.rows: list[tuple] = []
        self.mode = "servo"


def run_case(case: Case, dt: float, spec_edit=None) -> tuple[list[dict], list[dict], float | None, list]:
    """One case on the spatial rig, measured as ``rigs/calibrate.py`` measures the planar hole (the same stages,
    windows and static tests): (kinetic segments, static tests, entry peak [N], rows)."""
    p, v = case.profile, case.speed_m_s
    rig = SpatialRig(dt, p, spec_edit)
    segs, stat, entry = [], [], None
    floor = SPATIAL_TABLE1.hole.depth - FLOOR_MARGIN_M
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
        entry = max(r[2] for r in rig.rows if r[6] == "in" and r[1] >= 0.0)
    else:  # extraction
        d0 = EXTRACTION_START_DEPTH_M
        rig.place(d0)
        rig.run_servo(0.0, "settle", lambda r: r[0] >= SETTLE_S)
        rig.fixture.reset(rig.data)
        stat.append({"name": f"{case.name} static", **rig.static_test(p.static_n, -1.0, "static")})
        rig.run_servo(-v, "out", lambda r: r[1] <= START_DEPTH_M)
        s_out = max((d0 - r[1] for r in rig.rows if r[6] == "out" and r[4] > 0), default=0.0)
        withdrawn = lambda r: d0 - r[1]  # noqa: E731
        segs.append(
            _segment(rig.rows, f"{case.name} kinetic 9.5+100s", "out", 0.003, d0 - FULL_ENGAGEMENT_DEPTH_M, -1.0,
                     depth_key=withdrawn)
        )  # fmt: skip
        segs.append(
            _segment(rig.rows, f"{case.name} out", "out", s_out + 0.003, d0 - START_DEPTH_M, -1.0, depth_key=withdrawn)
        )
    return segs, stat, entry, rig.rows


def calibrate_spatial(
    cases: Iterable[Case] = CASES,
    dt_list: Sequence[float] = (0.001,),
    out_dir: str | Path | None = None,
    spec_edit: Callable[[mujoco.MjSpec], None] | None = None,
) -> dict:
    """Every case at every physics dt [s]; the shape of ``rigs/calibrate.py``'s friction.json (top level: the
    largest dt). Writes ``out_dir``/friction.json when ``out_dir`` is given."""
    dts = sorted({float(dt) for dt in dt_list})
    bad = [dt for dt in dts if not (math.isfinite(dt) and 0.0 < dt <= MAX_DT_S)]
    if bad or not dts:
        raise ValueError(f"physics dt must be in (0, {MAX_DT_S}] s, got {bad or 'none'}")
    cases = list(cases)
    per_dt = {}
    for dt in dts:
        segs, stat, entry = [], [], None
        for c in cases:
            s, st, e, _ = run_case(c, dt, spec_edit)
            segs += s
            stat += st
            entry = e if entry is None else entry
        per_dt[repr(dt)] = {"segments": segs, "static": stat, "entry_peak_n": entry}
    main = per_dt[repr(max(dts))]
    out = {"model": "spatial_robot", "dt_s": max(dts), **main, "per_dt": per_dt}
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "friction.json").write_text(json.dumps(out, indent=2))
    return out


def calibrate_spatial_scenario(scenario, out_dir: str | Path | None = None, dt_list: Sequence[float] = ()) -> dict:
    """`spacerobot-mj friction SPATIAL_SCENARIO [--dt DT ...]`: the scenario's friction profile at its own contact
    speed on the spatial rig, at the scenario's physics dt (the top-level figures) and at every dt of ``dt_list``
    [s] (the shape of ``rigs/calibrate.py``'s ``calibrate_scenario``; no plot)."""
    from .calibrate import scenario_speed

    profile = FrictionProfile.from_dict(scenario.friction)
    if profile.kind == "none":
        raise ValueError(f"{scenario.source}: friction.kind is 'none': nothing to calibrate")
    case = Case(scenario.name, profile, scenario_speed(scenario))
    res = calibrate_spatial((case,), [scenario.physics_dt_s, *dt_list], out_dir=None)
    main = res["per_dt"][repr(float(scenario.physics_dt_s))]
    out = {**res, "dt_s": float(scenario.physics_dt_s), **main, "scenario": scenario.name}
    if out_dir is not None:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        (Path(out_dir) / "friction.json").write_text(json.dumps(out, indent=2))
    return out


def _scenario_case(path: str) -> Case:
    """The friction profile and contact speed of a scenario file (the planar scenarios' 5.1-5.3 are the spatial
    ones' too)."""
    from ..core.scenario import load_scenario
    from .calibrate import scenario_speed

    sc = load_scenario(path)
    return Case(sc.name, FrictionProfile.from_dict(sc.friction), scenario_speed(sc))


if __name__ == "__main__":  # pragma: no cover
    import argparse
    import sys
    import time

    ap = argparse.ArgumentParser(prog="python -m spacerobot_mj.rigs.spatial_calibrate")
    ap.add_argument("out")
    ap.add_argument("--dt", type=float, nargs="+", default=[0.001], help="physics dt [s]")
    ap.add_argument("--scenario", nargs="+", default=[], help="scenario files (default: the three paper cases)")
    a = ap.parse_args()
    t0 = time.time()
    res = calibrate_spatial([_scenario_case(s) for s in a.scenario] or CASES, a.dt, a.out)
    print("\n".join(summary_lines(res)))
    fails = bar_failures(res)
    print(f"wrote {a.out}/friction.json ({time.time() - t0:.1f} s); bar: {'met' if not fails else fails}")
    sys.exit(1 if fails else 0)
