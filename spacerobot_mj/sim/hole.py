"""The hole's geometry as the metrics need it, without MuJoCo (docs/contact.md, docs/metrics.md).

Where the plug is "in the hole": its tip below the mouth, between the walls (laterally within the gap the walls
leave the plug, wider by the chamfer near the mouth, and, while only part of a round nose is below the mouth, by the
room the nose leaves there), and, once its cylinder is in, tilted less than the geometric limit arccos(d/D) at which
a peg of width d fits a hole of width D at all (Whitney 1982). A tip below the mouth plane anywhere else is beside
the hole: depth does not count there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CONTACT_STATES",
    "FULL_ENGAGEMENT_DEPTH_M",
    "IN_HOLE_TILT_TOL_RAD",
    "IN_HOLE_TOL_M",
    "PLUG_OUT_DEPTH_M",
    "HoleOpening",
]

#: The recorded ``contact_state`` of the clearance hole (sim/recorder.py): no wall touched, one wall, both walls
#: (two-point contact), two-point contact while pushed along the axis yet not moving (jammed or wedged).
CONTACT_STATES = ("free", "one-point", "two-point", "jammed")

#: The pads bear on the plug's cylindrical section once the tip is this deep [m]: the rounded nose meets the
#: pads at 12.2 mm and the resistance ramps up over the next ~4 mm.
FULL_ENGAGEMENT_DEPTH_M = 0.016
#: Tip depth above which a lost pad contact means the plug is out [m] (the nose clears at ~12 mm).
PLUG_OUT_DEPTH_M = 0.02
#: Slack of the lateral bound of "in the hole" [m]: contact penetration is micrometres; a tip beside the hole is
#: at least a wall thickness (10 mm) out.
IN_HOLE_TOL_M = 1e-3
#: Slack of the tilt bound [rad].
IN_HOLE_TILT_TOL_RAD = 1e-3
#: Levels of the chamfer at which the plug's section is checked against the opening (the 45 deg chamfer and a round
#: nose both widen upwards, so the narrowest room may lie between the mouth and the chamfer's foot).
GAP_LEVELS = 17


@dataclass(frozen=True)
class HoleOpening:
    """The room the hole leaves the plug.

    Attributes:
        half_width_m: the walls' inner faces from the hole axis, below the chamfer [m] (D/2).
        chamfer_m: the 45 deg chamfer's leg at the mouth [m] (0: none).
        depth_m: the hole's depth, mouth to floor [m].
        plug_radius_m: the plug's half width [m] (d/2).
        nose_radius_m: the radius of the plug's round nose [m] (a capsule's: d/2); 0 for a flat end.
    """

    half_width_m: float
    chamfer_m: float
    depth_m: float
    plug_radius_m: float
    nose_radius_m: float = 0.0

    @property
    def tilt_limit_rad(self) -> float:
        """arccos(d/D): the largest tilt at which the plug fits between the walls at all [rad]."""
        return math.acos(min(1.0, self.plug_radius_m / self.half_width_m))

    def half_section(self, h: np.ndarray) -> np.ndarray:
        """The plug's half width at height ``h`` >= 0 above its tip [m]: the round nose's sqrt(r_n² - (r_n - h)²)
        plus the flat part d/2 - r_n; d/2 above the nose (and at the tip of a flat end)."""
        h, r = np.maximum(np.asarray(h, dtype=float), 0.0), self.nose_radius_m
        return self.plug_radius_m - r + np.sqrt(np.maximum(r * r - (r - np.minimum(h, r)) ** 2, 0.0))

    def gap(self, depth: np.ndarray) -> np.ndarray:
        """How far off the hole's axis the tip may be at tip ``depth`` [m] below the mouth with the plug between the
        walls [m]: the least, over the levels z from the mouth down to the chamfer's foot (or the tip), of the
        opening there, D/2 + max(chamfer - z, 0), minus the plug's half width at that level (:meth:`half_section`);
        below the chamfer the opening is D/2 and the plug at most as wide as at the foot. For a flat end (r_n = 0)
        this is D/2 - d/2 + max(chamfer - depth, 0)."""
        depth = np.asarray(depth, dtype=float)
        z = np.clip(depth, 0.0, self.chamfer_m)[..., None] * np.linspace(0.0, 1.0, GAP_LEVELS)
        room = self.half_width_m + self.chamfer_m - z - self.half_section(depth[..., None] - z)
        return room.min(axis=-1)

    def inside(self, depth: np.ndarray, lateral: np.ndarray, tilt: np.ndarray) -> np.ndarray:
        """Rows where the tip is in the hole: 0 < ``depth`` <= the hole's depth [m], |``lateral``| [m] within the gap
        (:meth:`gap`: the chamfer and the round nose near the mouth, plus :data:`IN_HOLE_TOL_M`) and, deeper than the
        nose and the chamfer, |``tilt``| [rad] within :attr:`tilt_limit_rad`."""
        depth, lateral, tilt = np.asarray(depth), np.asarray(lateral), np.asarray(tilt)
        gap = self.gap(depth) + IN_HOLE_TOL_M
        shallow = depth <= self.plug_radius_m + self.chamfer_m
        tilted = np.abs(tilt) > self.tilt_limit_rad + IN_HOLE_TILT_TOL_RAD
        return (depth > 0.0) & (depth <= self.depth_m + IN_HOLE_TOL_M) & (np.abs(lateral) <= gap) & (shallow | ~tilted)
