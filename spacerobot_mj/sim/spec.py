"""What describes a plant, without MuJoCo: the model variant, the clearance hole's geometry and the plug's
misalignment in the gripper, the friction profile of the pad hole, the rates, the initial pose and the force
limit. The scenario loader builds a :class:`PlantSpec` (``spacerobot_mj.core.scenario``); :mod:`.mjcf` compiles it
and :class:`~.plant.Plant` runs it. Parsing a scenario imports this module, never MuJoCo.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any

__all__ = ["EVENTS", "PROFILE_KINDS", "VARIANTS", "ClearanceHole", "FrictionProfile", "PlantSpec"]

VARIANTS = ("insertion", "extraction", "clearance")
"""Model variants of the one robot file (:mod:`.mjcf`)."""
PROFILE_KINDS = ("none", "constant", "jump", "extraction")
EVENTS = ("first contact", "friction jump", "breakaway", "plug out")
"""What the pad fixture reports (:mod:`.friction`), in the order it checks them."""


@dataclass(frozen=True)
class FrictionProfile:
    """What resistance the hole opposes to the plug, per scenario (Liu & Chen 2023, Section 5)."""

    kind: str = "constant"
    """One of ``PROFILE_KINDS``: "none" (pads off), "constant" (5.1), "jump" (5.2: the friction jumps at a depth,
    the paper's "jam"), "extraction" (5.3)."""
    kinetic_n: float = 9.5
    """Sliding friction [N] while the plug moves in the pads ("constant", "jump" before the jump,
    "extraction" at s = 0 after breakaway)."""
    jump_depth_m: float = 0.041
    """"jump": plug-tip depth below the mouth [m] whose first crossing raises friction to ``jump_n``."""
    jump_n: float = 19.5
    """"jump": friction [N] from the jump on, static hold and sliding alike (one mu in MuJoCo)."""
    static_n: float = 18.5
    """"extraction": static limit [N] held by the clamp until the plug first breaks away."""
    slope_n_per_m: float = 100.0
    """"extraction": growth of sliding friction [N/m] with the withdrawn length s [m] since the
    start: F = kinetic_n + slope_n_per_m * s after breakaway, 0 once the plug has left the pads."""

    def __post_init__(self) -> None:
        if self.kind not in PROFILE_KINDS:
            raise ValueError(f"unknown friction profile kind {self.kind!r}; valid: {', '.join(PROFILE_KINDS)}")
        for f in fields(self):
            if f.name == "kind":
                continue
            v = getattr(self, f.name)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0:
                raise ValueError(f"friction profile {f.name} must be a finite number >= 0, got {v!r}")

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FrictionProfile:
        """Build from a mapping (e.g. a scenario file); unknown keys raise ValueError."""
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(d) - set(valid))
        if unknown:
            raise ValueError(
                f"unknown friction profile key(s) {', '.join(map(repr, unknown))}; valid keys: {', '.join(valid)}"
            )
        kind = str(d["kind"]) if "kind" in d else cls.kind
        return cls(kind, **{k: float(v) for k, v in d.items() if k != "kind"})

    def to_dict(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class ClearanceHole:
    """Parameters of the clearance hole. ``plug="box"`` makes the plug a sharp-cornered box of the
    same width and length (the geometry of the jamming theory); ``"capsule"`` keeps its round nose."""

    clearance: float = 0.01  # c = (D - d)/D [-], in (0, 0.5)
    chamfer_m: float = 0.0  # 45 deg chamfer leg at each mouth corner [m], < the wall thickness
    mu: float = 0.5  # Coulomb friction of the walls and floor [-], > 0
    plug: str = "capsule"

    def validate(self, wall_thickness: float) -> None:
        if not 0.0 < self.clearance < 0.5:
            raise ValueError(f"clearance ratio c = {self.clearance} must be in (0, 0.5)")
        if not self.mu > 0.0:
            raise ValueError(f"friction mu = {self.mu} must be > 0")
        if not 0.0 <= self.chamfer_m < wall_thickness:
            raise ValueError(f"chamfer {self.chamfer_m} m must be in [0, {wall_thickness}) m (the wall thickness)")
        if self.plug not in ("capsule", "box"):
            raise ValueError(f"plug {self.plug!r} must be 'capsule' or 'box'")


@dataclass(frozen=True)
class PlantSpec:
    """One scenario's ground truth, as the plant needs it.

    Attributes:
        variant: one of :data:`VARIANTS`.
        friction: the pad hole's friction profile (unused by the clearance variant).
        hole: the clearance variant's hole (None otherwise).
        lateral_offset_m, tilt_rad: the clearance variant's plug misalignment in the gripper [m, rad].
        physics_dt_s, control_dt_s: rates [s]; control an integer multiple of physics.
        initial_q_theta: [theta0..theta3] at t = 0 [rad].
        force_limit_n: net contact force on the plug above which (for 50 ms) the run stops [N].
    """

    variant: str = "insertion"
    friction: FrictionProfile = field(default_factory=FrictionProfile)
    hole: ClearanceHole | None = None
    lateral_offset_m: float = 0.0
    tilt_rad: float = 0.0
    physics_dt_s: float = 0.001
    control_dt_s: float = 0.001
    initial_q_theta: tuple[float, float, float, float] = (0.0, math.pi / 6, math.pi / 3, math.pi / 3)
    force_limit_n: float = 50.0

    @property
    def substeps(self) -> int:
        """Physics steps per control step."""
        return round(self.control_dt_s / self.physics_dt_s)
