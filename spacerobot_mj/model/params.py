"""Inertial and geometric parameters of the planar space robot (Liu & Chen 2023, Table 1).

A :class:`RobotParams` is what a model-based controller *believes*; the MJCF in ``models/`` is
what is true. ``TABLE1`` is the paper's set; ``spacerobot_mj.sim.truth_params`` builds the set of
the compiled MJCF; :meth:`RobotParams.perturbed` makes the uncertain sets of an uncertainty study.

Every body is described in its own frame, paper convention: a frame's +y is the direction of
the link at zero joint angle, angles turn clockwise, so a vector (0, L) of a body at absolute
angle phi points along (L sin phi, L cos phi) in the frame above it (Liu & Chen 2023, eq. 4).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

__all__ = ["BodyParams", "RobotParams", "TABLE1"]


@dataclass(frozen=True)
class BodyParams:
    """One rigid body of the chain.

    Attributes:
        mass: m_i [kg].
        inertia: I_i about the body's centre of mass, out of the plane [kg·m²].
        com: centre of mass in the body frame (x, y) [m]; (0, d_i) for the paper's links.
        length: distance from this body's joint to the next joint along body +y [m] (L_i).
    """

    mass: float
    inertia: float
    com: tuple[float, float]
    length: float


@dataclass(frozen=True)
class RobotParams:
    """Carrier, three links and the plug (Liu & Chen 2023, Table 1 and eq. 4).

    Attributes:
        carrier: body 0; its frame origin is the carrier reference point O0 and its ``length``
            is L0, the distance O0 -> O1 along carrier +y [m].
        links: bodies 1..3; ``links[2].length`` is L3, joint 3 -> gripper [m].
        payload: the plug, rigidly held at the gripper, or ``None`` when nothing is held.
        tool_length: distance from the gripper to the tracked point B_t along link-3 +y [m]
            (Lt while the plug is held; 0 when the gripper itself is tracked).
    """

    carrier: BodyParams
    links: tuple[BodyParams, BodyParams, BodyParams]
    payload: BodyParams | None
    tool_length: float

    @property
    def total_mass(self) -> float:
        """Total mass of the free-floating system [kg]."""
        return (
            self.carrier.mass
            + sum(b.mass for b in self.links)
            + (self.payload.mass if self.payload is not None else 0.0)
        )

    def bodies(self) -> list[BodyParams]:
        """Carrier, links and (if held) payload, in chain order."""
        out = [self.carrier, *self.links]
        if self.payload is not None:
            out.append(self.payload)
        return out

    def perturbed(
        self,
        carrier_mass_scale: float = 1.0,
        payload_mass_scale: float = 1.0,
        link3_com_shift: float = 0.0,
    ) -> RobotParams:
        """A parameter set that differs from this one as a real robot's belief would.

        Args:
            carrier_mass_scale: carrier mass and inertia factor [-] (0.9: 10 % fuel used).
            payload_mass_scale: plug mass and inertia factor [-] (1.2: a 20 % heavier part).
            link3_com_shift: shift of link 3's centre of mass along the link [m] (thermal bending).
        """
        c = self.carrier
        carrier = replace(c, mass=c.mass * carrier_mass_scale, inertia=c.inertia * carrier_mass_scale)
        l3 = self.links[2]
        link3 = replace(l3, com=(l3.com[0], l3.com[1] + link3_com_shift))
        payload = self.payload
        if payload is not None:
            payload = replace(
                payload, mass=payload.mass * payload_mass_scale, inertia=payload.inertia * payload_mass_scale
            )
        return replace(self, carrier=carrier, links=(self.links[0], self.links[1], link3), payload=payload)

    def for_task(self, holding: bool, tracked: str) -> RobotParams:
        """This robot with the plug held or not, tracking B_t ("plug_tip") or the "gripper"."""
        base = self if holding else replace(self, payload=None)
        return replace(base, tool_length=self.tool_length if tracked == "plug_tip" else 0.0)

    def without_payload(self) -> RobotParams:
        """The same robot with an empty gripper, tracking the gripper point (Lt -> 0)."""
        return replace(self, payload=None, tool_length=0.0)

    def as_dict(self) -> dict:
        """Plain-data form for logs and metadata."""

        def body(b: BodyParams | None) -> dict | None:
            if b is None:
                return None
            return {"mass": b.mass, "inertia": b.inertia, "com": list(b.com), "length": b.length}

        return {
            "carrier": body(self.carrier),
            "links": [body(b) for b in self.links],
            "payload": body(self.payload),
            "tool_length": self.tool_length,
        }


#: Liu & Chen 2023, Table 1. The plug is taken uniform (CoM at Lt/2): the paper does not say.
TABLE1 = RobotParams(
    carrier=BodyParams(mass=20.0, inertia=12.8, com=(0.0, 0.0), length=0.5),
    links=(
        BodyParams(mass=3.0, inertia=1.0, com=(0.0, 0.5), length=1.0),
        BodyParams(mass=3.0, inertia=1.0, com=(0.0, 0.5), length=1.0),
        BodyParams(mass=1.0, inertia=0.01, com=(0.0, 0.15), length=0.3),
    ),
    payload=BodyParams(mass=1.0, inertia=0.001, com=(0.0, 0.05), length=0.1),
    tool_length=0.1,
)
