"""The robot scene's pad hole turned into a rigid clearance hole (model variant ``clearance``).

:func:`apply_clearance_hole` edits an MjSpec of ``models/space_robot/scene.xml``: the friction pads,
their clamps and sensors are deleted; the two walls are moved so that the hole width is
D = d/(1 - c) for the plug width d = 2 x plug radius (clearance ratio c = (D - d)/D, Whitney 1982 sec. 3);
an optional 45 deg chamfer of ``chamfer_m`` at each mouth corner turns each wall into a convex prism
mesh. Friction is MuJoCo's Coulomb contact only (no fixture, no frictionloss, no switching): the
walls and the floor carry ``priority="1"`` so that their mu and the jamming contact settings of
docs/contact.md ("Clearance hole") win the pair's mixing with the plug. The scene's ``<option>`` is
not changed: the rig measured these settings with implicitfast at dt = 0.5 ms (docs/jamming.md).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from .spec import ClearanceHole

__all__ = ["ClearanceHole", "apply_clearance_hole", "misalign_plug", "JAM_SOLREF", "JAM_SOLIMP", "WALL_SENSORS"]

JAM_SOLREF = (0.004, 1.0)
"""Contact time constant [s] and damping ratio [-] of the jamming rig (docs/contact.md)."""
JAM_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
"""Contact impedance d0, dwidth [-], width [m], midpoint, power [-] of the jamming rig (docs/contact.md)."""

WALLS = ("hole_wall_left", "hole_wall_right")
PAD_BODIES = ("pad_left", "pad_right")
CLAMPS = ("clamp_left", "clamp_right")
PAD_SENSORS = ("pad_left_contact", "pad_right_contact")
#: Ground-truth contact sensors of the clearance hole: the plug touches the left / right wall (one-point,
#: two-point contact; the recorder's ``contact_state``).
WALL_SENSORS = ("wall_left_contact", "wall_right_contact")


def apply_clearance_hole(spec: mujoco.MjSpec, hole: ClearanceHole | None = None) -> mujoco.MjSpec:
    """Turn the scene's pad hole into the clearance hole ``hole`` (in place; returns ``spec``)."""
    hole = hole or ClearanceHole()
    walls = [spec.geom(n) for n in WALLS]
    w = float(walls[0].size[0])  # half thickness [m]
    depth = 2.0 * float(walls[0].size[1])  # wall length along the hole axis [m]
    half_z = float(walls[0].size[2])
    hole.validate(2.0 * w)
    for key in spec.keys:  # the pad joints were the last two qpos, the clamps the last two ctrl
        key.qpos = list(key.qpos)[:-2]
        key.ctrl = list(key.ctrl)[:-2]
    for name in CLAMPS:
        spec.delete(spec.actuator(name))
    for name in PAD_SENSORS:
        spec.delete(spec.sensor(name))
    for name in PAD_BODIES:
        spec.delete(spec.body(name))

    plug = spec.geom("plug")
    r = float(plug.size[0])
    if hole.plug == "box":
        length = float(spec.site("plug_tip").pos[1])
        plug.type = mujoco.mjtGeom.mjGEOM_BOX
        plug.fromto = [math.nan] * 6
        plug.size = [r, length / 2, r]
        plug.pos = [0.0, length / 2, 0.0]
    D = 2.0 * r / (1.0 - hole.clearance)

    for side, wall in zip((-1.0, 1.0), walls):
        if hole.chamfer_m > 0.0:
            _chamfered(spec, wall, side, D, 2.0 * w, depth, half_z, hole.chamfer_m)
        else:
            wall.pos = [side * (D / 2 + w), -depth / 2, 0.0]
    for g in (*walls, spec.geom("hole_floor")):
        g.priority = 1
        g.friction = [hole.mu, 0.005, 0.0001]
        g.solref = list(JAM_SOLREF)
        g.solimp = list(JAM_SOLIMP)
    for sensor, wall in zip(WALL_SENSORS, WALLS):
        names = [g.name for g in spec.geoms if g.name.startswith(wall)] or [wall]  # a chamfered wall is several
        for i, geom in enumerate(names):
            spec.add_sensor(
                name=sensor if i == 0 else f"{sensor}_{i}",
                type=mujoco.mjtSensor.mjSENS_CONTACT,
                objtype=mujoco.mjtObj.mjOBJ_GEOM,
                objname=geom,
                reftype=mujoco.mjtObj.mjOBJ_GEOM,
                refname="plug",
                intprm=[1, 0, 1],  # data = "found", no reduction, one contact
            )
    return spec


def misalign_plug(spec: mujoco.MjSpec, lateral_m: float = 0.0, tilt_rad: float = 0.0) -> mujoco.MjSpec:
    """Hold the plug off its nominal grasp: shifted ``lateral_m`` [m] along the gripper's x and turned
    ``tilt_rad`` [rad] clockwise (the paper's angle sense) about the grasp point. The controller's belief keeps
    the nominal grasp: it does not know (in place; returns ``spec``)."""
    plug = spec.body("plug")
    pos = list(plug.pos)
    plug.pos = [pos[0] + lateral_m, pos[1], pos[2]]
    half = -0.5 * tilt_rad  # clockwise = about -z
    plug.quat = [math.cos(half), 0.0, 0.0, math.sin(half)]
    return spec


def _chamfered(spec, wall, side: float, D: float, t: float, depth: float, half_z: float, ch: float) -> None:
    """Replace a box wall by a convex prism mesh (hole frame: x lateral, -y into the hole, z out of
    plane): inner face at |x| = D/2 below the chamfer, a 45 deg face from (D/2, -ch) to (D/2 + ch, 0)."""
    x0 = D / 2
    profile = [(x0, -depth), (x0, -ch), (x0 + ch, 0.0), (x0 + t, 0.0), (x0 + t, -depth)]
    verts = [(side * x, y, z) for x, y in profile for z in (-half_z, half_z)]
    mesh = spec.add_mesh(name=f"{wall.name}_mesh", uservert=np.asarray(verts).ravel().tolist())
    del mesh
    wall.type = mujoco.mjtGeom.mjGEOM_MESH
    wall.meshname = f"{wall.name}_mesh"
    wall.pos = [0.0, 0.0, 0.0]
