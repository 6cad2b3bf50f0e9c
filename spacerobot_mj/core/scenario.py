"""Scenario files: strict TOML into frozen dataclasses (unknown keys are errors naming the valid ones).

A scenario holds the experiment (stages with X_d(t) and F_yd(t), impedance, friction profile),
the controller and its belief (uncertainty), and the rates. Physical truth stays in the MJCF.
Every problem raises :class:`ScenarioError` naming the file, the key and the problem.
See docs/scenarios.md for the format.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..controllers.base import IMPEDANCE_MODES
from .errors import ScenarioError

if TYPE_CHECKING:
    from ..model.params import RobotParams
    from ..model.spatial_params import SpatialRobotParams
    from ..sim.spec import PlantSpec
    from .sensing import SensingConfig

__all__ = [
    "ScenarioError",
    "Stage",
    "Scenario",
    "load_scenario",
    "parse_scenario",
    "apply_overrides",
    "with_impedance",
    "with_overrides",
    "bundled_scenarios",
    "resolve_path",
]

TRACKED = ("plug_tip", "gripper")
#: the robots a scenario runs on (its ``model`` key): the planar paper robot (default) and the spatial one
MODELS = ("space_robot", "spatial_robot")
#: the spatial robot's ground-truth variants (sim/spatial_model.py)
SPATIAL_VARIANTS = ("insertion", "extraction")
HOLE_KEYS = ("clearance", "chamfer_m", "mu", "plug", "lateral_offset_m", "tilt_rad")
#: the ``[success]`` table: the force behaviour a run must show besides its target (docs/scenarios.md)
SUCCESS_KEYS = ("force_excess_n", "max_stick_slip_events", "static_breakaways", "breakaway_tolerance")


def _err(src: str, key: str, problem: str) -> ScenarioError:
    return ScenarioError(f"{src}: {key}: {problem}")


def _check_keys(src: str, where: str, table: dict, valid: tuple[str, ...], required: tuple[str, ...] = ()) -> None:
    if not isinstance(table, dict):
        raise _err(src, where or "(top level)", f"expected a table, got {type(table).__name__}")
    for k in table:
        if k not in valid:
            near = difflib.get_close_matches(k, valid, n=1)
            hint = f" (did you mean {near[0]!r}?)" if near else ""
            raise _err(src, f"{where}.{k}" if where else k, f"unknown key{hint}; valid keys: {', '.join(valid)}")
    for k in required:
        if k not in table:
            raise _err(src, f"{where}.{k}" if where else k, "missing required key")


def _num(src: str, key: str, v, lo: float | None = None, hi: float | None = None, strict_lo: bool = False) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _err(src, key, f"expected a number, got {type(v).__name__} {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise _err(src, key, f"must be finite, got {v}")
    if lo is not None and (v <= lo if strict_lo else v < lo):
        raise _err(src, key, f"must be {'>' if strict_lo else '>='} {lo}, got {v}")
    if hi is not None and v > hi:
        raise _err(src, key, f"must be <= {hi}, got {v}")
    return v


def _vec4(src: str, key: str, v) -> tuple[float, float, float, float]:
    if not isinstance(v, list) or len(v) != 4:
        raise _err(src, key, f"expected a list of 4 numbers [theta0, x, y, theta_t], got {v!r}")
    return tuple(_num(src, f"{key}[{i}]", x) for i, x in enumerate(v))  # type: ignore[return-value]


def _choice(src: str, key: str, v, valid: tuple[str, ...]) -> str:
    if v not in valid:
        raise _err(src, key, f"must be one of {', '.join(valid)}; got {v!r}")
    return v


@dataclass(frozen=True)
class DesiredPath:
    """X_d(t) over a stage: a quintic from the stage's start pose to ``to`` over the stage, or
    piecewise-linear ``points`` [[t, theta0, x, y, theta_t], ...] [s, rad, m, m, rad]."""

    kind: str
    to: tuple[float, ...] = ()
    points: tuple[tuple[float, ...], ...] = ()


@dataclass(frozen=True)
class Stage:
    """One stage of a scenario (Liu & Chen 2023, section 5).

    Attributes:
        name: label used in metrics and logs.
        t_start, t_end: stage interval [s].
        X_d: desired trajectory.
        F_yd: piecewise-linear desired force points ((t [s], F [N]), ...); constant if one point.
        impedance: "off", "virtual" (paper) or "measured".
        axis: task direction n in X coordinates (insertion [0, 0, -1, 0]).
        tracked: the tracked point: "plug_tip" (B_t) or "gripper".
        holding: the gripper holds the plug (the controller's model includes it).
        grasp: the ground truth closes the grasp at t_start (extraction).
        settle_s: errors in [t_start, t_start + settle_s) are excluded from the spec check [s].
        contact: this stage is in the paper's comparison window (its contact stage).
    """

    name: str
    t_start: float
    t_end: float
    X_d: DesiredPath
    F_yd: tuple[tuple[float, float], ...]
    impedance: str
    axis: tuple[float, float, float, float]
    tracked: str
    holding: bool
    grasp: bool
    settle_s: float
    contact: bool


@dataclass(frozen=True)
class Scenario:
    """A whole experiment, loaded and validated.

    Attributes:
        name, description, paper_section: labels.
        duration_s: simulated time [s].
        seed: seed of the sensor-noise generator.
        variant: ground-truth model variant ("insertion", "extraction", or "clearance": the insertion into a
            rigid clearance hole, docs/jamming.md; the spatial robot has the first two).
        hole: the ``[hole]`` table of the clearance variant (clearance ratio, chamfer [m], mu, plug shape, the
            plug's misalignment in the gripper: lateral_offset_m [m], tilt_rad [rad]); empty otherwise.
        initial_q_theta: [theta0..theta3] at t = 0 [rad].
        physics_dt_s, control_dt_s: rates [s]; control is an integer multiple of physics.
        controller: controller name; controller_options: its constructor overrides.
        uncertainty: carrier_mass_scale, payload_mass_scale, link3_com_shift_m of the belief.
        friction: the ground-truth friction profile (spacerobot_mj.sim.friction), every key explicit (defaults
            filled in).
        force_limit_n: contact force above which the run counts as failed [N].
        sensing: the ``[sensors]`` and ``[actuators]`` tables (:mod:`spacerobot_mj.core.sensing`, docs/sensing.md).
        success: the ``[success]`` table, the criteria checked besides the target and the force limit (a key
            absent: not checked): ``force_excess_n`` [N], |mean sliding e_F - floor| at most this;
            ``max_stick_slip_events``; ``static_breakaways``, the number of breakaways from a static hold;
            ``breakaway_tolerance`` [-], each within this fraction of its static limit (docs/scenarios.md).
        stages: the stages, contiguous from 0 to duration_s.
        source: the file it came from.
        model: the robot, one of :data:`MODELS`: "space_robot" (the planar robot of Liu & Chen 2023, default) or
            "spatial_robot" (docs/spatial_model.md; its X_d rows are the planar ones lifted to 3-D,
            docs/scenarios.md).
    """

    name: str
    description: str
    paper_section: str
    duration_s: float
    seed: int
    variant: str
    initial_q_theta: tuple[float, float, float, float]
    physics_dt_s: float
    control_dt_s: float
    controller: str
    controller_options: dict
    uncertainty: dict
    friction: dict
    force_limit_n: float
    sensing: SensingConfig
    stages: tuple[Stage, ...]
    source: str = ""
    raw: dict = field(default_factory=dict, compare=False, repr=False)
    hole: dict = field(default_factory=dict)
    success: dict = field(default_factory=dict)
    model: str = "space_robot"

    @property
    def spatial(self) -> bool:
        """The scenario runs on the spatial robot."""
        return self.model == "spatial_robot"

    @property
    def spatial_belief(self) -> SpatialRobotParams:
        """What a controller believes of the spatial robot: its parameter set perturbed by ``[uncertainty]`` (the
        carrier, the plug, the hand's CoM: the planar belief's three errors)."""
        from ..model.spatial_params import SPATIAL_TABLE1

        unc = self.uncertainty
        return SPATIAL_TABLE1.perturbed(
            carrier_mass_scale=unc["carrier_mass_scale"],
            payload_mass_scale=unc["payload_mass_scale"],
            link3_com_shift=unc["link3_com_shift_m"],
        )

    @property
    def substeps(self) -> int:
        return round(self.control_dt_s / self.physics_dt_s)

    def text(self) -> str:
        """The text of the file it came from ("" if it came from no file)."""
        src = Path(self.source) if self.source else None
        return src.read_text(encoding="utf-8") if src is not None and src.is_file() else ""

    @property
    def belief(self) -> RobotParams:
        """What a controller believes of the robot: Liu & Chen 2023, Table 1, perturbed by ``[uncertainty]``."""
        from ..model.params import TABLE1

        unc = self.uncertainty
        return TABLE1.perturbed(
            carrier_mass_scale=unc["carrier_mass_scale"],
            payload_mass_scale=unc["payload_mass_scale"],
            link3_com_shift=unc["link3_com_shift_m"],
        )

    @property
    def plant(self) -> PlantSpec:
        """The ground truth this scenario runs on (:class:`~spacerobot_mj.sim.spec.PlantSpec`)."""
        from ..sim.spec import ClearanceHole, FrictionProfile, PlantSpec

        h = self.hole
        clearance = self.variant == "clearance"
        hole = ClearanceHole(h["clearance"], h["chamfer_m"], h["mu"], h["plug"]) if clearance else None
        return PlantSpec(
            variant=self.variant,
            friction=FrictionProfile.from_dict(self.friction),
            hole=hole,
            lateral_offset_m=float(h.get("lateral_offset_m", 0.0)),
            tilt_rad=float(h.get("tilt_rad", 0.0)),
            physics_dt_s=self.physics_dt_s,
            control_dt_s=self.control_dt_s,
            initial_q_theta=self.initial_q_theta,
            force_limit_n=self.force_limit_n,
        )

    def resolve_controller(self, spec: str) -> str:
        """A controller spec with a relative ``file.py:Name`` path taken from the scenario file's folder when the
        file is there (else as given, from the working directory)."""
        where, sep, name = spec.rpartition(":")
        if not sep or not where.endswith(".py") or Path(where).is_absolute() or not self.source:
            return spec
        beside = Path(self.source).resolve().parent / where
        return f"{beside}:{name}" if beside.is_file() and not Path(where).is_file() else spec


TOP = (
    "name", "description", "paper_section", "duration_s", "seed", "variant", "initial_q_theta",
    "physics", "control", "uncertainty", "friction", "stages", "force_limit_n", "sensors", "actuators", "hole",
    "success", "model",
)  # fmt: skip
STAGE_KEYS = (
    "name", "t_start", "t_end", "X_d", "F_yd", "impedance", "axis", "tracked", "holding", "grasp",
    "settle_s", "contact",
)  # fmt: skip
UNCERTAINTY_KEYS = ("carrier_mass_scale", "payload_mass_scale", "link3_com_shift_m")
FRICTION_KEYS = ("kind", "kinetic_n", "jump_depth_m", "jump_n", "static_n", "slope_n_per_m")


def _trajectory(src: str, key: str, v, t0: float, t1: float) -> DesiredPath:
    if not isinstance(v, dict):
        raise _err(src, key, "expected a table {quintic_to = [...]} or {points = [[t, th0, x, y, tht], ...]}")
    _check_keys(src, key, v, ("quintic_to", "points"))
    if ("quintic_to" in v) == ("points" in v):
        raise _err(src, key, "give exactly one of quintic_to, points")
    if "quintic_to" in v:
        return DesiredPath(kind="quintic", to=_vec4(src, f"{key}.quintic_to", v["quintic_to"]))
    pts = v["points"]
    if not isinstance(pts, list) or not pts:
        raise _err(src, f"{key}.points", "expected a non-empty list of [t, theta0, x, y, theta_t]")
    out = []
    for i, p in enumerate(pts):
        if not isinstance(p, list) or len(p) != 5:
            raise _err(src, f"{key}.points[{i}]", f"expected [t, theta0, x, y, theta_t], got {p!r}")
        out.append(tuple(_num(src, f"{key}.points[{i}]", x) for x in p))
    ts = [p[0] for p in out]
    if any(b <= a for a, b in zip(ts, ts[1:])):
        raise _err(src, f"{key}.points", "times must increase")
    if ts[0] > t0 + 1e-12 or ts[-1] < t1 - 1e-12:
        raise _err(src, f"{key}.points", f"must cover the stage [{t0}, {t1}], covers [{ts[0]}, {ts[-1]}]")
    return DesiredPath(kind="points", points=tuple(out))


def _force(src: str, key: str, v) -> tuple[tuple[float, float], ...]:
    if isinstance(v, int | float) and not isinstance(v, bool):
        return ((0.0, _num(src, key, v)),)
    if not isinstance(v, list) or not v:
        raise _err(src, key, "expected a number [N] or a list of [t, F] points")
    out = []
    for i, p in enumerate(v):
        if not isinstance(p, list) or len(p) != 2:
            raise _err(src, f"{key}[{i}]", f"expected [t, F], got {p!r}")
        out.append((_num(src, f"{key}[{i}]", p[0]), _num(src, f"{key}[{i}]", p[1])))
    if any(b[0] <= a[0] for a, b in zip(out, out[1:])):
        raise _err(src, key, "times must increase")
    return tuple(out)


def _int(src: str, key: str, v, lo: int = 0) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _err(src, key, f"expected an integer, got {type(v).__name__} {v!r}")
    if v < lo:
        raise _err(src, key, f"must be >= {lo}, got {v}")
    return v


def _success(src: str, table) -> dict:
    """The ``[success]`` table (see :class:`Scenario`), validated; absent keys are not checked."""
    if table is None:
        return {}
    _check_keys(src, "success", table, SUCCESS_KEYS)
    out: dict = {}
    if "force_excess_n" in table:
        out["force_excess_n"] = _num(src, "success.force_excess_n", table["force_excess_n"], 0.0, 1e3)
    for k in ("max_stick_slip_events", "static_breakaways"):
        if k in table:
            out[k] = _int(src, f"success.{k}", table[k])
    if "breakaway_tolerance" in table:
        out["breakaway_tolerance"] = _num(src, "success.breakaway_tolerance", table["breakaway_tolerance"], 0.0, 1.0,
                                          strict_lo=True)  # fmt: skip
    return out


def _bool(src: str, key: str, v) -> bool:
    if not isinstance(v, bool):
        raise _err(src, key, f"expected true or false, got {v!r}")
    return v


def parse_scenario(raw: dict, src: str = "<scenario>") -> Scenario:
    """Validate a parsed TOML table (see docs/scenarios.md)."""
    _check_keys(src, "", raw, TOP, required=("name", "duration_s", "stages", "control", "physics"))
    name = raw["name"]
    if not isinstance(name, str) or not name:
        raise _err(src, "name", "expected a non-empty string")
    duration = _num(src, "duration_s", raw["duration_s"], 0.0, 3600.0, strict_lo=True)
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise _err(src, "seed", f"expected a non-negative integer, got {seed!r}")
    pdt, cdt, controller, options = _rates_and_control(src, raw["physics"], raw["control"])
    uncertainty = _uncertainty(src, raw.get("uncertainty", {}))
    fr = raw.get("friction", {"kind": "none"})
    profile = _friction(src, fr)
    from ..sim.spec import VARIANTS

    model = _choice(src, "model", raw.get("model", "space_robot"), MODELS)
    variant = _choice(src, "variant", raw.get("variant", "insertion"), SPATIAL_VARIANTS if model != MODELS[0] else
                      VARIANTS)  # fmt: skip
    q0 = _vec4(src, "initial_q_theta", raw.get("initial_q_theta", [0.0, math.pi / 6, math.pi / 3, math.pi / 3]))
    from .sensing import parse_sensing

    sensing = parse_sensing(raw.get("sensors"), raw.get("actuators"), src, cdt)
    flim = _num(src, "force_limit_n", raw.get("force_limit_n", 50.0), 0.0, 1e5, strict_lo=True)
    stages = _stages(src, raw["stages"], duration)
    if variant in ("insertion", "clearance") and any(not s.holding or s.grasp for s in stages):
        raise _err(src, "variant", f"an {variant} scenario holds the plug in every stage and never grasps")
    hole = _hole(src, raw.get("hole"), variant)
    success = _success(src, raw.get("success"))
    if variant == "clearance" and fr.get("kind", "none") != "none":
        raise _err(src, "friction.kind", "the clearance hole's friction is MuJoCo's contact alone: use kind = 'none'")
    if model == "spatial_robot":
        _check_spatial(src, raw, stages)
    return Scenario(
        name=name,
        description=str(raw.get("description", "")),
        paper_section=str(raw.get("paper_section", "")),
        duration_s=duration,
        seed=seed,
        variant=variant,
        initial_q_theta=q0,
        physics_dt_s=pdt,
        control_dt_s=cdt,
        controller=controller,
        controller_options=dict(options),
        uncertainty=uncertainty,
        friction=profile,
        force_limit_n=flim,
        sensing=sensing,
        hole=hole,
        success=success,
        stages=stages,
        source=src,
        raw=raw,
        model=model,
    )


def _check_spatial(src: str, raw: dict, stages: tuple[Stage, ...]) -> None:
    """What the spatial robot's run supports today: ideal sensors and drives, task axes in the arm's plane (a
    direction of the tip's position: its theta0 and theta_t components zero)."""
    for key in ("sensors", "actuators"):
        table = raw.get(key)
        if table and (set(table) - {"preset"} or table.get("preset", "ideal") != "ideal"):
            raise _err(src, key, "the spatial robot runs with ideal sensors and drives only (docs/spatial_model.md)")
    for i, st in enumerate(stages):
        if st.axis[0] != 0.0 or st.axis[3] != 0.0:
            raise _err(src, f"stages[{i}].axis", f"the spatial robot's task axis is a direction of the tip's position "
                       f"[0, x, y, 0], got {list(st.axis)}")  # fmt: skip


def _rates_and_control(src: str, physics, control) -> tuple[float, float, str, dict]:
    """The ``[physics]`` and ``[control]`` tables: physics dt, control dt (an integer multiple), controller, options."""
    _check_keys(src, "physics", physics, ("dt_s",), required=("dt_s",))
    _check_keys(src, "control", control, ("dt_s", "controller", "options"), required=("dt_s", "controller"))
    pdt = _num(src, "physics.dt_s", physics["dt_s"], 1e-5, 0.01)
    cdt = _num(src, "control.dt_s", control["dt_s"], 1e-5, 0.1)
    ratio = cdt / pdt
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise _err(src, "control.dt_s", f"must be an integer multiple of physics.dt_s = {pdt}, got {cdt}")
    controller = control["controller"]
    if not isinstance(controller, str):
        raise _err(src, "control.controller", f"expected a controller name or file.py:Name, got {controller!r}")
    options = control.get("options", {})
    if not isinstance(options, dict):
        raise _err(src, "control.options", "expected a table of constructor overrides")
    return pdt, cdt, controller, options


def _uncertainty(src: str, unc) -> dict:
    """The ``[uncertainty]`` table: the controller's belief as scales and shifts of Table 1, defaults explicit."""
    _check_keys(src, "uncertainty", unc, UNCERTAINTY_KEYS)
    return {
        "carrier_mass_scale": _num(src, "uncertainty.carrier_mass_scale", unc.get("carrier_mass_scale", 1.0), 0.1, 10),
        "payload_mass_scale": _num(src, "uncertainty.payload_mass_scale", unc.get("payload_mass_scale", 1.0), 0.1, 10),
        "link3_com_shift_m": _num(src, "uncertainty.link3_com_shift_m", unc.get("link3_com_shift_m", 0.0), -0.3, 0.3),
    }


def _friction(src: str, fr) -> dict:
    """The ``[friction]`` table as the fixture's profile, every key explicit (what the fixture and metrics use)."""
    if isinstance(fr, dict) and (fr.get("kind") == "jam" or {"jam_depth_m", "jam_n"} & set(fr)):
        raise _err(src, "friction", "the kind 'jam' is now 'jump' and its keys jump_depth_m, jump_n (the paper's 5.2 "
                   "friction jump; 'jam' names the physical jamming of the clearance hole)")  # fmt: skip
    _check_keys(src, "friction", fr, FRICTION_KEYS, required=("kind",))
    from ..sim.spec import PROFILE_KINDS, FrictionProfile

    _choice(src, "friction.kind", fr["kind"], PROFILE_KINDS)
    for k in FRICTION_KEYS[1:]:
        if k in fr:
            _num(src, f"friction.{k}", fr[k], 0.0, 1e4)
    try:
        return FrictionProfile.from_dict(fr).to_dict()
    except (TypeError, ValueError) as exc:
        raise _err(src, "friction", str(exc)) from None


def _stages(src: str, stages_raw, duration: float) -> tuple[Stage, ...]:
    """The ``[[stages]]``: contiguous from 0 to ``duration`` [s], each desired pose reachable."""
    if not isinstance(stages_raw, list) or not stages_raw:
        raise _err(src, "stages", "expected at least one [[stages]] table")
    stages: list[Stage] = []
    t_prev = 0.0
    for i, s in enumerate(stages_raw):
        st = _stage(src, f"stages[{i}]", s, t_prev)
        stages.append(st)
        t_prev = st.t_end
    if abs(t_prev - duration) > 1e-9:
        raise _err(src, "duration_s", f"stages end at {t_prev} but duration_s is {duration}")
    return tuple(stages)


def _stage(src: str, key: str, s, t_prev: float) -> Stage:
    """One ``[[stages]]`` table, starting where the previous stage ended (``t_prev`` [s])."""
    _check_keys(src, key, s, STAGE_KEYS, required=("name", "t_start", "t_end", "X_d"))
    t0 = _num(src, f"{key}.t_start", s["t_start"], 0.0)
    t1 = _num(src, f"{key}.t_end", s["t_end"], 0.0)
    if abs(t0 - t_prev) > 1e-9:
        what = "overlaps the previous stage" if t0 < t_prev else "leaves a gap after the previous stage"
        raise _err(src, f"{key}.t_start", f"{what}: starts at {t0}, previous ends at {t_prev}")
    if t1 <= t0:
        raise _err(src, f"{key}.t_end", f"must be after t_start = {t0}, got {t1}")
    axis = _vec4(src, f"{key}.axis", s.get("axis", [0, 0, -1, 0]))
    if abs(np.linalg.norm(axis) - 1.0) > 1e-9:
        raise _err(src, f"{key}.axis", f"must be a unit vector, got {axis}")
    settle = _num(src, f"{key}.settle_s", s.get("settle_s", 0.0), 0.0, t1 - t0)
    st = Stage(
        name=str(s["name"]),
        t_start=t0,
        t_end=t1,
        X_d=_trajectory(src, f"{key}.X_d", s["X_d"], t0, t1),
        F_yd=_force(src, f"{key}.F_yd", s.get("F_yd", 0.0)),
        impedance=_choice(src, f"{key}.impedance", s.get("impedance", "off"), IMPEDANCE_MODES),
        axis=axis,
        tracked=_choice(src, f"{key}.tracked", s.get("tracked", "plug_tip"), TRACKED),
        holding=_bool(src, f"{key}.holding", s.get("holding", True)),
        grasp=_bool(src, f"{key}.grasp", s.get("grasp", False)),
        settle_s=settle,
        contact=_bool(src, f"{key}.contact", s.get("contact", False)),
    )
    poses = [st.X_d.to] if st.X_d.kind == "quintic" else [p[1:] for p in st.X_d.points]
    for j, pose in enumerate(poses):
        sub = "quintic_to" if st.X_d.kind == "quintic" else f"points[{j}]"
        _check_reachable(src, f"{key}.X_d.{sub}", pose, st.tracked)
    return st


def _hole(src: str, table, variant: str) -> dict:
    """The ``[hole]`` table (clearance variant only), validated as the model will use it."""
    if table is None:
        table = {}
    if variant != "clearance":
        if table:
            raise _err(src, "hole", "only the 'clearance' variant has a [hole] table")
        return {}
    _check_keys(src, "hole", table, HOLE_KEYS)
    out = {
        "clearance": _num(src, "hole.clearance", table.get("clearance", 0.01)),
        "chamfer_m": _num(src, "hole.chamfer_m", table.get("chamfer_m", 0.0), 0.0),
        "mu": _num(src, "hole.mu", table.get("mu", 0.5)),
        "plug": table.get("plug", "capsule"),
        "lateral_offset_m": _num(src, "hole.lateral_offset_m", table.get("lateral_offset_m", 0.0), -0.01, 0.01),
        "tilt_rad": _num(src, "hole.tilt_rad", table.get("tilt_rad", 0.0), -0.2, 0.2),
    }
    from ..sim.spec import ClearanceHole

    c = out["clearance"]
    try:
        ClearanceHole(c, out["chamfer_m"], out["mu"], out["plug"]).validate(0.01)
    except ValueError as exc:
        raise _err(src, "hole", str(exc)) from None
    limit = math.acos(1.0 - c)  # the geometric limit of the tilt in the hole, arccos(d/D) (Whitney 1982)
    if abs(out["tilt_rad"]) >= limit:
        raise _err(src, "hole.tilt_rad", f"|{out['tilt_rad']}| is beyond the geometric limit arccos(d/D) = "
                   f"{limit:.4f} rad of clearance {c}")  # fmt: skip
    return out


def _check_reachable(src: str, key: str, pose, tracked: str) -> None:
    """Inverse-kinematics check of a desired pose (Liu & Chen 2023, eq. 4) with Table 1 lengths: joint 3 lies
    L3 (+ Lt for the plug tip) back along the tracked frame, and within reach of the two-link arm L1, L2."""
    from ..model import TABLE1
    from ..model.kinematics import chain_lengths

    L1, L2, L3 = chain_lengths(TABLE1.for_task(True, tracked)).tolist()  # the segments of eq. 4
    _, x, y, th = pose
    wx, wy = x - L3 * math.sin(th), y - L3 * math.cos(th)
    r = math.hypot(wx, wy)
    lo, hi = abs(L1 - L2), L1 + L2
    if not (lo + 1e-9 <= r <= hi - 1e-9):
        raise _err(
            src, key, f"unreachable pose {list(pose)}: joint 3 would be {r:.3f} m from O1, the arm reaches "
            f"{lo:.3f}-{hi:.3f} m (docs/scenarios.md: the paper's x_d = 2.604 is read as 1.178)",
        )  # fmt: skip


def apply_overrides(raw: dict, overrides: dict[str, object]) -> dict:
    """A deep copy of a parsed scenario file with each dotted key set (a study's dispersions, :func:`with_overrides`).

    A key is a path of tables: a top-level ``key`` (a whole table too), ``table.key``, ``table.sub.key`` (any depth;
    missing tables are created), ``stages.<stage name>.key`` (the stage by its name, which may hold dots) and, last,
    one element of a list by index: ``sensors.wrist_force.bias_n[0]``, ``stages.insert.X_d.quintic_to[2]`` (the list
    must be in ``raw``). A path that does not lead there (no such stage, a scalar where a table is needed, no list
    or an index past its end) raises :class:`ScenarioError` naming the key; values are not checked here (the
    loader does that).
    """
    out = copy.deepcopy(raw)
    for key, v in overrides.items():
        path, index = _split_index(key)
        table, parts = _override_root(out, key, path)
        for p in parts[:-1]:
            table = table.setdefault(p, {})
            if not isinstance(table, dict):
                raise ScenarioError(f"{key}: {p!r} is not a table")
        last = parts[-1]
        if index is None:
            table[last] = v
            continue
        items = table.get(last)
        if not isinstance(items, list) or index >= len(items):
            have = f"a list of {len(items)}" if isinstance(items, list) else "no list"
            raise ScenarioError(f"{key}: the scenario has {have} at {path!r}, no element {index} to set")
        table[last] = [*items[:index], v, *items[index + 1 :]]
    return out


def _split_index(key: str) -> tuple[str, int | None]:
    """``path[i]`` -> (path, i); a key without a trailing index -> (key, None)."""
    if key.endswith("]") and "[" in key:
        path, _, i = key[:-1].rpartition("[")
        if i.isdigit() and path:
            return path, int(i)
        raise ScenarioError(f"{key}: expected path[index] with a non-negative integer index")
    return key, None


def _override_root(raw: dict, key: str, path: str) -> tuple[dict, list[str]]:
    """The table a dotted path starts in and its remaining parts: the stage named by the longest stage name that
    ``stages.<name>.`` matches, or the file's top level."""
    if not path.startswith("stages."):
        return raw, path.split(".")
    rest = path.removeprefix("stages.")
    stages = [s for s in raw.get("stages", []) if isinstance(s, dict) and isinstance(s.get("name"), str)]
    named = [s for s in stages if rest.startswith(s["name"] + ".") and len(rest) > len(s["name"]) + 1]
    if not named:
        names = ", ".join(s["name"] for s in stages) or "(none)"
        raise ScenarioError(f"{key}: no stage of that name; stages: {names}")
    stage = max(named, key=lambda s: len(s["name"]))
    return stage, rest[len(stage["name"]) + 1 :].split(".")


def with_overrides(scenario: Scenario, overrides: Mapping[str, Any]) -> Scenario:
    """The scenario with the dotted keys of :func:`apply_overrides` set, validated as its file would be (a bad key or
    value is a :class:`ScenarioError` naming the scenario file and the key)."""
    if not overrides:
        return scenario
    try:
        raw = apply_overrides(scenario.raw, dict(overrides))
    except ScenarioError as exc:
        raise ScenarioError(f"{scenario.source}: {exc}") from None
    return parse_scenario(raw, scenario.source)


def with_impedance(scenario: Scenario, mode: str | None) -> Scenario:
    """The scenario with every impedance stage switched to ``mode`` ("virtual": the paper's reading,
    "measured"); stages with impedance "off" stay off. ``None`` returns it unchanged."""
    if mode is None:
        return scenario
    _choice(scenario.source, "impedance", mode, IMPEDANCE_MODES[1:])
    stages = tuple(replace(s, impedance=mode) if s.impedance != "off" else s for s in scenario.stages)
    return replace(scenario, stages=stages)


def bundled_scenarios() -> list[str]:
    """Names of the scenario files shipped with the package (``scenarios/``)."""
    from ..resources import bundled

    return bundled("scenarios")


def resolve_path(name_or_path: str) -> Path:
    """The scenario file that ``name_or_path`` names: a file if it is one; a run folder's ``scenario.toml`` (rerun
    that run); else a bundled name (a folder in the working directory named like a bundled scenario does not
    shadow it); else the path as given (missing: the caller says so)."""
    from ..resources import scenario_path

    p = Path(name_or_path)
    if p.is_file():
        return p
    if p.is_dir() and (p / "scenario.toml").is_file():
        return p / "scenario.toml"
    if name_or_path in bundled_scenarios():
        return scenario_path(name_or_path)
    return p


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario file; raises ScenarioError (one line) on any problem."""
    path = resolve_path(str(name_or_path))
    src = str(path)
    if not path.is_file():
        what = "a folder without scenario.toml" if path.is_dir() else "file not found"
        names = ", ".join(bundled_scenarios()) or "(none)"
        raise ScenarioError(f"{src}: {what}; a scenario is a .toml file or a bundled name: {names}")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{src}: cannot read: {exc}") from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{src}: TOML syntax error: {exc}") from None
    return parse_scenario(raw, src)
