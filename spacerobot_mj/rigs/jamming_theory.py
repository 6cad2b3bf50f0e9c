"""Quasi-static theory of a planar rigid peg in a two-wall clearance hole: pure math, no MuJoCo.

Jamming and wedging after Simunovic (1979, MIT thesis "An information approach to parts mating",
ch. 4, the two-point-contact force balance) and Whitney (1982, "Quasi-static assembly of compliantly
supported rigid parts", J. Dyn. Sys. Meas. Control 104(1):65, sections 3 (geometry), 4 (jamming
diagram) and 5 (wedging)). The equations were re-derived here (docs/jamming.md) and cross-checked
against a transcription of Whitney's MIT 2.875 lecture slides; every function says which relation it is.

Notation (docs/jamming.md has the figure):

=========  =====================================================================================
symbol     meaning
=========  =====================================================================================
d, r       peg width, r = d/2 [m]
D          hole width [m]; clearance ratio c = (D - d)/D [-]
theta      tilt of the peg axis from the hole axis, > 0 towards wall A [rad]
l          axial distance from the tip face to the mouth-corner contact (contact 1) [m]
mu         Coulomb friction coefficient, both contacts [-]
F_x, F_z   applied force at the tip centre: F_z > 0 into the hole, F_x > 0 towards wall A [N]
M          applied moment about the tip centre, > 0 increases theta [N·m]
X, Y       X = F_x/F_z, Y = M/(r F_z) [-]
lambda     lambda = l/(mu d) [-] (Whitney 1982, sec. 4)
=========  =====================================================================================

Contact 2 is the tip corner on wall A; contact 1 is the mouth corner of wall B against the peg side.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "clearance_ratio",
    "hole_width",
    "max_tilt",
    "two_point_depth",
    "tip_depth",
    "tilt_at_depth",
    "whitney_line",
    "whitney_parallelogram",
    "exact_line",
    "exact_contact_forces",
    "wedging_possible",
    "wedging_possible_small_angle",
]


def hole_width(d: float, c: float) -> float:
    """Hole width D [m] of clearance ratio c = (D - d)/D [-] for a peg of width d [m]."""
    return d / (1.0 - c)


def clearance_ratio(d: float, D: float) -> float:
    """c = (D - d)/D [-] (Whitney 1982, sec. 3), d and D in [m]."""
    return (D - d) / D


def max_tilt(d: float, D: float) -> float:
    """theta_m = arccos(d/D) [rad], ~ sqrt(2c): the largest tilt at which the peg enters
    (Whitney 1982, sec. 3; the minimum over theta of the two-point depth l_2). d, D in [m]."""
    return math.acos(d / D)


def two_point_depth(theta: float, d: float, D: float) -> float:
    """l_2(theta) = (D - d cos(theta))/sin(theta) [m], the axial depth of the mouth contact at
    which two-point contact begins at tilt theta [rad]; exact 2-D form of Whitney 1982 sec. 3
    (l sin(theta) + d cos(theta) = D; small angle: l_2 ~ c D/theta). d, D in [m]."""
    if not 0.0 < theta < max_tilt(d, D):
        raise ValueError(f"tilt {theta} rad outside (0, arccos(d/D) = {max_tilt(d, D)}) rad")
    return (D - d * math.cos(theta)) / math.sin(theta)


def tip_depth(theta: float, d: float, D: float) -> float:
    """Depth of the tip-face centre below the mouth at the onset of two-point contact [m]:
    l_2 cos(theta) - r sin(theta) (geometry of Whitney 1982 sec. 3). theta [rad], d, D [m]."""
    return two_point_depth(theta, d, D) * math.cos(theta) - 0.5 * d * math.sin(theta)


def tilt_at_depth(l: float, d: float, D: float) -> float:
    """The tilt theta [rad] of two-point contact at mouth-contact depth l [m]: the smaller root of
    l sin(theta) + d cos(theta) = D (Whitney 1982, sec. 3). Needs l > sqrt(D^2 - d^2)."""
    R = math.hypot(l, d)
    if R <= D or l <= math.sqrt(D * D - d * d):
        raise ValueError(f"depth l = {l} m is too shallow for two-point contact (needs > {math.sqrt(D * D - d * d)} m)")
    return math.asin(D / R) - math.atan2(d, l)


def whitney_line(X: np.ndarray | float, mu: float, lam: float) -> np.ndarray | float:
    """Small-angle two-point jamming line, tilt A: the peg slides in iff Y < lambda - mu (1 + lambda) X
    (Whitney 1982, sec. 4, the two-point side of the jamming diagram). X, Y, lambda [-]."""
    return lam - mu * (1.0 + lam) * np.asarray(X)


def whitney_parallelogram(mu: float, lam: float) -> np.ndarray:
    """Vertices (X, Y) [-] of Whitney's jamming parallelogram (Whitney 1982, sec. 4, fig. 6):
    the sides X = +-1/mu (one-point contact) and Y = +-lambda - mu (1 + lambda) X (two-point), closed
    (5 rows, the first repeated)."""
    v = [(-1 / mu, 2 * lam + 1), (1 / mu, -1.0), (1 / mu, -(2 * lam + 1)), (-1 / mu, 1.0)]
    return np.array([*v, v[0]])


def _balance(theta: float, l: float, d: float, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact-geometry force and moment columns of the two contact forces (per unit normal force)
    and their lever arms about the tip centre, in the frame x towards wall A, z up (hole axis -z)."""
    r = 0.5 * d
    s, co = math.sin(theta), math.cos(theta)
    a = np.array([s, -co])  # peg axis, into the hole
    n = np.array([co, s])  # normal of the peg's wall-B face, pointing into the peg
    F1 = n - mu * a  # mouth corner: normal onto the face, friction along the axis opposing insertion
    F2 = np.array([-1.0, mu])  # tip corner on wall A: normal -x, friction +z opposing insertion
    p1 = -l * a - r * n  # contact points relative to the tip centre
    p2 = r * n
    cross = lambda u, v: u[0] * v[1] - u[1] * v[0]  # noqa: E731  (planar moment, > 0 increases theta)
    forces = np.column_stack([F1, F2])
    moments = np.array([cross(p1, F1), cross(p2, F2)])
    return forces, moments


def exact_contact_forces(X: float, l: float, d: float, D: float, mu: float) -> tuple[float, float, float]:
    """(f_1, f_2, Y*) on the verge of sliding in two-point contact, exact geometry: the true contact
    points at the tilt theta(l), the mouth normal perpendicular to the peg face and its friction along
    the peg axis (Simunovic 1979 ch. 4 / Whitney 1982 sec. 4 force balance without the small-angle
    step). Unit applied axial force F_z = 1 N at the tip, F_x = X; f_1, f_2 [N] per newton of F_z,
    Y* = M/(r F_z) [-]. l, d, D [m]."""
    theta = tilt_at_depth(l, d, D)
    forces, moments = _balance(theta, l, d, mu)
    applied = np.array([X, -1.0])  # F_x towards wall A, F_z = 1 into the hole (-z)
    f = np.linalg.solve(forces, -applied)
    M = -float(moments @ f)
    return float(f[0]), float(f[1]), M / (0.5 * d)


def exact_line(X: np.ndarray | float, l: float, d: float, D: float, mu: float) -> np.ndarray | float:
    """Y*(X) [-] of the exact-geometry two-point jamming line (see exact_contact_forces). l, d, D [m]."""
    Xa = np.atleast_1d(np.asarray(X, dtype=float))
    Y = np.array([exact_contact_forces(float(x), l, d, D, mu)[2] for x in Xa])
    return Y if np.ndim(X) else float(Y[0])


def wedging_possible(l: float, d: float, D: float, mu: float) -> bool:
    """Exact-geometry wedging condition (Whitney 1982, sec. 5): self-equilibrated contact forces exist
    iff the line through the two contact points lies inside both friction cones (half-angle atan mu).
    l, d, D [m]."""
    theta = tilt_at_depth(l, d, D)
    r = 0.5 * d
    s, co = math.sin(theta), math.cos(theta)
    a, n = np.array([s, -co]), np.array([co, s])
    p1, p2 = -l * a - r * n, r * n
    u = (p2 - p1) / np.linalg.norm(p2 - p1)  # from contact 1 to contact 2
    half = math.atan(mu)
    ang1 = math.acos(min(1.0, float(u @ n)))  # contact 1 pushes along +n (towards wall A)
    ang2 = math.acos(min(1.0, float(-u @ np.array([-1.0, 0.0]))))  # contact 2 pushes along -x
    return ang1 < half and ang2 < half


def wedging_possible_small_angle(lam: float) -> bool:
    """Small-angle wedging condition l/d < mu, i.e. lambda < 1 (Whitney 1982, sec. 5; equivalently
    theta > c/mu at two-point contact). lambda [-]."""
    return lam < 1.0
