"""Parameters of the spatial free-floating space robot: the one source of both of its models.

The ground truth (``models/spatial_robot/spatial_robot.xml``, written by :mod:`spacerobot_mj.sim.spatial_mjcf`)
and the controllers' model (:mod:`spacerobot_mj.model.spatial`, on Pinocchio) are both built from
:data:`SPATIAL_TABLE1`; ``tests/test_spatial_mjcf.py`` checks the checked-in MJCF against it. Pure numpy: no
MuJoCo, no Pinocchio.

Frames. Every body frame is parallel to its parent's at zero joint angles (no fixed rotations anywhere),
so the whole robot at q = 0 is described in the carrier frame: the carrier's origin O0 is its centre of
mass, its top face is the plane y = L0, the arm is mounted at O1 = (0, L0, 0) and points along +y at
q = 0. Each joint turns about the axis given in its body frame (MuJoCo ``<joint axis>``, Pinocchio
``JointModelRevoluteUnaligned``). The pitch joints turn about -z as the planar model's hinges do, so with
the shoulder yaw and both wrist rolls at 0 the arm moves in the carrier's x-y plane and is the planar
robot of Liu & Chen 2023, eq. 4 (``q[1], q[2], q[4]`` = the paper's theta1, theta2, theta3; a segment of
length L at absolute angle phi points along (L sin phi, L cos phi)). The spherical wrist (q[3], q[4], q[5]
about axes through one point) sits where the planar joint 3 is.

Provenance of every number: ``models/spatial_robot/README.md`` and docs/spatial_model.md (a table that
``tests/test_spatial_mjcf.py`` checks against this module).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

__all__ = [
    "ARM_JOINTS",
    "SPATIAL_TABLE1",
    "FixtureBody",
    "Hole",
    "Link",
    "SpatialRobotParams",
    "box_inertia",
    "cylinder_inertia",
]

Vec3 = tuple[float, float, float]
#: The arm's joints in chain order (MuJoCo joint names, Pinocchio joint names).
ARM_JOINTS = ("shoulder_yaw", "shoulder_pitch", "elbow_pitch", "wrist_roll", "wrist_pitch", "wrist_twist")


def box_inertia(m: float, a: float, b: float, c: float) -> Vec3:
    """Principal moments [kg m²] of a uniform box of mass ``m`` [kg] and edges a, b, c [m] along x, y, z."""
    return (m * (b * b + c * c) / 12.0, m * (a * a + c * c) / 12.0, m * (a * a + b * b) / 12.0)


def cylinder_inertia(m: float, r: float, h: float, axis: int) -> Vec3:
    """Principal moments [kg m²] of a uniform solid cylinder (mass ``m`` [kg], radius ``r`` [m], height
    ``h`` [m]) whose axis is body axis ``axis`` (0 x, 1 y, 2 z)."""
    axial, transverse = round(m * r * r / 2.0, 12), round(m * (3.0 * r * r + h * h) / 12.0, 12)
    return tuple(axial if i == axis else transverse for i in range(3))  # type: ignore[return-value]


@dataclass(frozen=True)
class Link:
    """One rigid body of the chain, carrier included.

    Attributes:
        name: body name (MJCF body, Pinocchio joint/frame stem).
        pos: origin of this body's frame in the parent body's frame at zero joint angles [m]; the joint
            sits at this origin.
        axis: joint axis in this body's frame (unit vector) [-]; ``None`` for the carrier (free joint).
        mass: m [kg].
        com: centre of mass in this body's frame [m].
        inertia: principal moments about the centre of mass, along this body's axes (the frame is a
            principal frame) [kg m²].
        torque_limit: actuator limit |tau| [N m] (the carrier: each of its three attitude torques).
        source: where the numbers come from (README tables).
    """

    name: str
    pos: Vec3
    axis: Vec3 | None
    mass: float
    com: Vec3
    inertia: Vec3
    torque_limit: float
    source: str


@dataclass(frozen=True)
class FixtureBody:
    """A body of the hole fixture, carried by the carrier (a friction pad).

    Attributes:
        name: body name.
        pos: body frame origin in the carrier frame [m] (at the pad's rest position q = 0).
        axis: slide axis in the carrier frame, pointing toward the hole axis [-].
        mass: [kg]; com [m] in the body frame; inertia: principal moments [kg m²].
    """

    name: str
    pos: Vec3
    axis: Vec3
    mass: float
    com: Vec3
    inertia: Vec3


@dataclass(frozen=True)
class Hole:
    """The round hole on the carrier's top face (Liu & Chen 2023, section 5.1; docs/paper-reading.md 1).

    Attributes:
        mouth: centre of the mouth in the carrier frame [m].
        depth: h [m], the bore's floor below the mouth along the axis.
        bore_radius: radius of the rigid bore wall [m] (the plug has ``plug_radius``: 6 mm clearance).
        plug_radius: the plug's radius [m] (a capsule: a cylinder with a rounded nose).
        pad_radius: the pads' ball radius [m]; the ball centres lie at plug_radius + pad_radius from the axis.
        pad_depth: the ball centres' depth below the mouth [m]: the planar pads' top end, so that the nose
            meets the pads at the planar hole's depths (12.2 mm; full engagement 16 mm, sim/hole.py).
    The hole's axis points out of the mouth along carrier +y; the plug goes in along -y.
    """

    mouth: Vec3 = (1.178, 0.5, 0.0)
    depth: float = 0.1
    bore_radius: float = 0.016
    plug_radius: float = 0.010
    pad_radius: float = 0.005
    pad_depth: float = 0.006


def _pads(hole: Hole, mass: float = 0.05, inertia: float = 5e-5) -> tuple[FixtureBody, ...]:
    """Four pads around the bore, 90 degrees apart, each on a radial slide toward the axis: ball plungers (the
    planar pads' 50 g, its ball at the pad's body origin)."""
    r = hole.plug_radius + hole.pad_radius
    mx, my, mz = hole.mouth
    out = []
    for name, (ux, uz) in (("pad_left", (-1, 0)), ("pad_right", (1, 0)), ("pad_back", (0, -1)), ("pad_front", (0, 1))):
        out.append(
            FixtureBody(
                name=name,
                pos=(mx + r * ux, my - hole.pad_depth, mz + r * uz),
                axis=(float(-ux), 0.0, float(-uz)),
                mass=mass,
                com=(0.0, 0.0, 0.0),
                inertia=(inertia, inertia, inertia),
            )
        )
    return tuple(out)


@dataclass(frozen=True)
class SpatialRobotParams:
    """Carrier, six arm links and the plug (Liu & Chen 2023, Table 1, carried over to 3-D; the rest assumed).

    Attributes:
        carrier: body 0, on a free joint; its frame origin O0 is its centre of mass.
        links: the six arm bodies in chain order (joints :data:`ARM_JOINTS`).
        gripper: the grasp point in the last link's frame [m] (L3 along +y: the planar gripper).
        plug: the payload, its frame origin at the grasp point, axis +y; ``pos`` is its frame in the
            gripper frame [m] and ``axis`` is None (rigidly held in the insertion variant).
        tool_length: Lt, the gripper to the plug tip B_t along the plug's +y [m].
        hole: the hole on the carrier.
        fixture: the hole's pads (carried by the carrier; lumped into it by the controllers' model).
    """

    carrier: Link
    links: tuple[Link, ...]
    gripper: Vec3
    plug: Link
    tool_length: float
    hole: Hole = field(default_factory=Hole)
    fixture: tuple[FixtureBody, ...] = ()

    @property
    def o1(self) -> Vec3:
        """The arm's mount point O1 in the carrier frame [m] (joint 1)."""
        return self.links[0].pos

    @property
    def total_mass(self) -> float:
        """Mass of the whole free-floating system [kg]: carrier, arm, plug, fixture."""
        return self.carrier.mass + sum(b.mass for b in self.links) + self.plug.mass + sum(f.mass for f in self.fixture)

    def rigid_carrier(self) -> tuple[float, np.ndarray, np.ndarray]:
        """The carrier lumped with its fixture at rest: mass [kg], CoM in the carrier frame [m], inertia tensor
        about that CoM in the carrier frame [kg m²] (the controllers' carrier; exact while the pads are still)."""
        parts = [(self.carrier.mass, np.zeros(3) + self.carrier.com, np.diag(self.carrier.inertia))]
        parts += [(f.mass, np.add(f.pos, f.com), np.diag(f.inertia)) for f in self.fixture]
        m = sum(p[0] for p in parts)
        c = sum((p[0] * p[1] for p in parts), np.zeros(3)) / m
        I = np.zeros((3, 3))
        for mi, ci, Ii in parts:
            r = ci - c
            I += Ii + mi * (float(r @ r) * np.eye(3) - np.outer(r, r))
        return m, c, I

    def perturbed(
        self, carrier_mass_scale: float = 1.0, payload_mass_scale: float = 1.0, link3_com_shift: float = 0.0
    ) -> SpatialRobotParams:
        """A belief that differs from this set as the planar robot's does (``RobotParams.perturbed``).

        Args:
            carrier_mass_scale: carrier mass and inertia factor [-] (0.9: 10 % fuel used).
            payload_mass_scale: plug mass and inertia factor [-] (1.2: a 20 % heavier part).
            link3_com_shift: shift of the hand's (the planar link 3's) centre of mass along it (+y) [m].
        """
        c, h, pl = self.carrier, self.links[5], self.plug

        def scaled(v: Vec3, k: float) -> Vec3:
            return (k * v[0], k * v[1], k * v[2])

        carrier = replace(c, mass=c.mass * carrier_mass_scale, inertia=scaled(c.inertia, carrier_mass_scale))
        hand = replace(h, com=(h.com[0], h.com[1] + link3_com_shift, h.com[2]))
        plug = replace(pl, mass=pl.mass * payload_mass_scale, inertia=scaled(pl.inertia, payload_mass_scale))
        return replace(self, carrier=carrier, links=(*self.links[:5], hand), plug=plug)

    def without_fixture(self) -> SpatialRobotParams:
        """The robot alone (no pads)."""
        return replace(self, fixture=())


def _spatial_table1() -> SpatialRobotParams:
    hole = Hole()
    carrier = Link(
        "carrier", (0.0, 0.0, 0.0), None, 20.0, (0.0, 0.0, 0.0), (10.0 / 3.0, 12.8, 12.8), 100.0,
        "m0 20 kg, I0 = I_zz 12.8 kg m² (Table 1); I_yy 12.8, I_xx 10/3: a uniform 2.585 x 1 x 1 m box (depth assumed)",
    )  # fmt: skip
    links = (
        Link(
            "shoulder", (0.0, 0.5, 0.0), (0.0, 1.0, 0.0), 0.2, (0.0, 0.0, 0.0), cylinder_inertia(0.2, 0.05, 0.1, 1),
            100.0, "assumed: a 0.2 kg yaw hub at O1 (L0 = 0.5 m, Table 1), solid cylinder r 50 mm, h 100 mm",
        ),
        Link(
            "upper_arm", (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), 3.0, (0.0, 0.5, 0.0), (1.0, 0.01, 1.0), 100.0,
            "link 1: m 3 kg, L1 1 m, d1 0.5 m, I 1 kg m² (Table 1) about both transverse axes; axial 0.01 assumed",
        ),
        Link(
            "forearm", (0.0, 1.0, 0.0), (0.0, 0.0, -1.0), 3.0, (0.0, 0.5, 0.0), (1.0, 0.01, 1.0), 100.0,
            "link 2: m 3 kg, L2 1 m, d2 0.5 m, I 1 kg m² (Table 1) about both transverse axes; axial 0.01 assumed",
        ),
        Link(
            "wrist_hub", (0.0, 1.0, 0.0), (0.0, 1.0, 0.0), 0.1, (0.0, 0.0, 0.0), cylinder_inertia(0.1, 0.03, 0.06, 1),
            50.0, "assumed: a 0.1 kg roll hub at the end of link 2, solid cylinder r 30 mm, h 60 mm",
        ),
        Link(
            "wrist_yoke", (0.0, 0.0, 0.0), (0.0, 0.0, -1.0), 0.1, (0.0, 0.0, 0.0), cylinder_inertia(0.1, 0.03, 0.06, 2),
            50.0, "assumed: a 0.1 kg pitch hub (the planar joint 3), solid cylinder r 30 mm, h 60 mm",
        ),
        Link(
            "hand", (0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 1.0, (0.0, 0.15, 0.0), (0.01, 0.001, 0.01), 50.0,
            "link 3: m 1 kg, L3 0.3 m, d3 0.15 m, I 0.01 kg m² (Table 1) about both transverse axes; "
            "axial 0.001 assumed",
        ),
    )  # fmt: skip
    plug = Link(
        "plug", (0.0, 0.0, 0.0), None, 1.0, (0.0, 0.05, 0.0), (0.001, 5e-5, 0.001), 0.0,
        "m_t 1 kg, L_t 0.1 m, I_t 0.001 kg m² transverse (Table 1); CoM at L_t/2 (assumed, uniform); "
        "axial 5e-5: a uniform 10 mm radius cylinder",
    )  # fmt: skip
    return SpatialRobotParams(
        carrier=carrier,
        links=links,
        gripper=(0.0, 0.3, 0.0),
        plug=plug,
        tool_length=0.1,
        hole=hole,
        fixture=_pads(hole),
    )


#: The spatial robot at the paper's scale (see the module docstring and the README's table).
SPATIAL_TABLE1 = _spatial_table1()
