"""Loading the ground-truth MJCF and resolving its names once, at build time (a miss lists the names there are).

Variants of the one robot file ``models/space_robot/space_robot.xml``:

- ``insertion``: the plug is rigidly held by the gripper (a child of link 3 with no joint);
- ``extraction``: three planar release joints (x, y, rotation in the gripper frame) let the plug
  sit in the hole apart from the arm; joint equalities that lock them are the grasp, switched on
  by the scenario. Added with MjSpec, so the file stays one robot;
- ``rigid_pads=True`` removes the pads' slide joints (used by tests of the rigid-body dynamics);
- ``clearance``: ``insertion`` with the pad hole turned into a rigid clearance hole (no pads, clamps
  or pad sensors; :mod:`spacerobot_mj.sim.clearance`, docs/jamming.md). Its ModelIndex has empty pad
  and clamp arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..model.params import BodyParams, RobotParams
from .clearance import apply_clearance_hole
from .hole import HoleOpening
from .spec import VARIANTS, ClearanceHole, PlantSpec

__all__ = [
    "scene_xml",
    "ModelIndex",
    "ModelNameError",
    "load_model",
    "hole_opening",
    "load_plant_model",
    "plant_mjspec",
    "truth_params",
]


ROBOT_JOINTS = ("theta0", "theta1", "theta2", "theta3")
BASE_JOINTS = ("carrier_x", "carrier_y")
ROBOT_ACTUATORS = ("tau0", "tau1", "tau2", "tau3")
RELEASE_JOINTS = ("release_x", "release_y", "release_rot")
GRASP_EQUALITIES = ("grasp_x", "grasp_y", "grasp_rot")
PAD_JOINTS = ("pad_left", "pad_right")
CLAMPS = ("clamp_left", "clamp_right")


def scene_xml() -> Path:
    """The scene file of the robot: ``models/space_robot/scene.xml`` of the package's models
    (:func:`spacerobot_mj.resources.models_dir`)."""
    from ..resources import models_dir

    return models_dir() / "space_robot" / "scene.xml"


class ModelNameError(KeyError):
    """A name the code needs is missing from the MJCF; the message lists the names that exist."""


def _id(model: mujoco.MjModel, objtype: mujoco.mjtObj, name: str, kind: str, count: int) -> int:
    i = mujoco.mj_name2id(model, objtype, name)
    if i < 0:
        names = [mujoco.mj_id2name(model, objtype, k) for k in range(count)]
        raise ModelNameError(f"no {kind} named {name!r} in the model; it has: {', '.join(n for n in names if n)}")
    return i


@dataclass(frozen=True)
class ModelIndex:
    """Every id and address the simulation uses, resolved at build time."""

    variant: str
    qpos_base: np.ndarray  # carrier x, y
    dof_base: np.ndarray
    qpos_theta: np.ndarray  # theta0..theta3
    dof_theta: np.ndarray
    act_robot: np.ndarray
    act_clamp: np.ndarray  # left, right pad clamps
    dof_pad: np.ndarray
    qpos_pad: np.ndarray
    qpos_release: np.ndarray  # empty unless extraction
    dof_release: np.ndarray
    eq_grasp: np.ndarray  # empty unless extraction
    body_carrier: int
    body_plug: int
    body_link3: int
    site_o1: int
    site_tip: int
    site_wrist: int
    site_gripper: int
    site_mouth: int
    geom_plug: int
    geom_pads: np.ndarray
    sensor_wrist_force: int  # address into sensordata (3 values, wrist frame)
    sensor_wrist_torque: int
    sensor_contact: int  # address: found, then net force (3, world frame)
    sensor_tip_in_carrier: int
    sensor_pads: np.ndarray  # addresses: plug-pad contact found, left and right
    sensor_tip_in_mouth: int  # address: plug tip in the hole mouth frame (3)

    @classmethod
    def build(cls, model: mujoco.MjModel, variant: str) -> ModelIndex:
        J, B, S, G, A, E, SN = (
            mujoco.mjtObj.mjOBJ_JOINT,
            mujoco.mjtObj.mjOBJ_BODY,
            mujoco.mjtObj.mjOBJ_SITE,
            mujoco.mjtObj.mjOBJ_GEOM,
            mujoco.mjtObj.mjOBJ_ACTUATOR,
            mujoco.mjtObj.mjOBJ_EQUALITY,
            mujoco.mjtObj.mjOBJ_SENSOR,
        )

        def jid(n: str) -> int:
            return _id(model, J, n, "joint", model.njnt)

        def qadr(names) -> np.ndarray:
            return np.array([model.jnt_qposadr[jid(n)] for n in names], dtype=int)  # noqa: B023

        def dadr(names) -> np.ndarray:
            return np.array([model.jnt_dofadr[jid(n)] for n in names], dtype=int)

        def sadr(n: str) -> int:
            return int(model.sensor_adr[_id(model, SN, n, "sensor", model.nsensor)])

        rel = RELEASE_JOINTS if variant == "extraction" else ()
        pads = mujoco.mj_name2id(model, J, PAD_JOINTS[0]) >= 0
        return cls(
            variant=variant,
            qpos_base=qadr(BASE_JOINTS),
            dof_base=dadr(BASE_JOINTS),
            qpos_theta=qadr(ROBOT_JOINTS),
            dof_theta=dadr(ROBOT_JOINTS),
            act_robot=np.array([_id(model, A, n, "actuator", model.nu) for n in ROBOT_ACTUATORS]),
            act_clamp=np.array([_id(model, A, n, "actuator", model.nu) for n in (CLAMPS if pads else ())], dtype=int),
            dof_pad=dadr(PAD_JOINTS if pads else ()),
            qpos_pad=qadr(PAD_JOINTS if pads else ()),
            qpos_release=qadr(rel),
            dof_release=dadr(rel),
            eq_grasp=np.array(
                [_id(model, E, n, "equality", model.neq) for n in (GRASP_EQUALITIES if rel else ())], dtype=int
            ),
            body_carrier=_id(model, B, "carrier", "body", model.nbody),
            body_plug=_id(model, B, "plug", "body", model.nbody),
            body_link3=_id(model, B, "link3", "body", model.nbody),
            site_o1=_id(model, S, "o1", "site", model.nsite),
            site_tip=_id(model, S, "plug_tip", "site", model.nsite),
            site_wrist=_id(model, S, "wrist", "site", model.nsite),
            site_gripper=_id(model, S, "gripper", "site", model.nsite),
            site_mouth=_id(model, S, "hole_mouth", "site", model.nsite),
            geom_plug=_id(model, G, "plug", "geom", model.ngeom),
            geom_pads=np.array(
                [_id(model, G, n, "geom", model.ngeom) for n in (("pad_left", "pad_right") if pads else ())], dtype=int
            ),
            sensor_wrist_force=sadr("wrist_force"),
            sensor_wrist_torque=sadr("wrist_torque"),
            sensor_contact=sadr("plug_contact"),
            sensor_tip_in_carrier=sadr("plug_tip_in_carrier"),
            sensor_pads=np.array([sadr("pad_left_contact"), sadr("pad_right_contact")] if pads else [], dtype=int),
            sensor_tip_in_mouth=sadr("plug_tip_in_mouth"),
        )


def build_spec(
    variant: str = "insertion", rigid_pads: bool = False, scene: Path | None = None, hole: ClearanceHole | None = None
) -> mujoco.MjSpec:
    """The MjSpec of a scene variant (see the module docstring); ``hole`` sets the clearance variant's hole."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown model variant {variant!r}; valid: {', '.join(VARIANTS)}")
    spec = mujoco.MjSpec.from_file(str(scene or scene_xml()))
    if variant == "extraction":
        plug = spec.body("plug")
        axes = ([1, 0, 0], [0, 1, 0], [0, 0, -1])
        types = (mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE)
        for name, axis, jt in zip(RELEASE_JOINTS, axes, types):
            plug.add_joint(name=name, type=jt, axis=axis)
        for name, joint in zip(GRASP_EQUALITIES, RELEASE_JOINTS):
            # joint1 = polycoef[0] while active: the grasp locks the release joint where it is.
            spec.add_equality(
                name=name,
                type=mujoco.mjtEq.mjEQ_JOINT,
                name1=joint,
                active=False,
                solref=[0.005, 1.0],
            )
    if variant == "clearance":
        apply_clearance_hole(spec, hole)
        return spec  # no pads left: rigid_pads has nothing to do
    if rigid_pads:
        for joint, clamp in zip(PAD_JOINTS, CLAMPS):
            spec.delete(spec.actuator(clamp))
            spec.delete(spec.joint(joint))
        for key in list(spec.keys):
            key.qpos = list(key.qpos)[:6] + list(key.qpos)[8:]
            key.ctrl = list(key.ctrl)[:4]
    return spec


def plant_mjspec(plant: PlantSpec) -> mujoco.MjSpec:
    """The MjSpec of a plant's ground truth: its variant, and for ``clearance`` its hole and the plug's
    misalignment in the gripper."""
    if plant.variant != "clearance":
        return build_spec(plant.variant)
    from .clearance import misalign_plug

    spec = build_spec("clearance", hole=plant.hole)
    return misalign_plug(spec, plant.lateral_offset_m, plant.tilt_rad)


def hole_opening(model: mujoco.MjModel, plant: PlantSpec) -> HoleOpening:
    """The room the hole leaves the plug (:class:`~.hole.HoleOpening`): the walls' inner faces of the MJCF's pad
    hole, or the clearance hole's D/2 = r/(1 - c) and chamfer (:mod:`.clearance`)."""
    G = mujoco.mjtObj.mjOBJ_GEOM
    plug = _id(model, G, "plug", "geom", model.ngeom)
    r = float(model.geom_size[plug, 0])
    nose = r if int(model.geom_type[plug]) == int(mujoco.mjtGeom.mjGEOM_CAPSULE) else 0.0  # a capsule's round end
    S = mujoco.mjtObj.mjOBJ_SITE
    mouth = model.site_pos[_id(model, S, "hole_mouth", "site", model.nsite)]
    bottom = model.site_pos[_id(model, S, "hole_bottom", "site", model.nsite)]
    depth = float(np.linalg.norm(bottom - mouth))
    if plant.variant == "clearance" and plant.hole is not None:
        return HoleOpening(r / (1.0 - plant.hole.clearance), plant.hole.chamfer_m, depth, r, nose)
    wall = _id(model, G, "hole_wall_left", "geom", model.ngeom)
    half = abs(float(model.geom_pos[wall, 0] - mouth[0])) - float(model.geom_size[wall, 0])
    return HoleOpening(half, 0.0, depth, r, nose)


def load_plant_model(plant: PlantSpec) -> tuple[mujoco.MjModel, ModelIndex]:
    """Compile :func:`plant_mjspec` and resolve its ids."""
    model = plant_mjspec(plant).compile()
    return model, ModelIndex.build(model, plant.variant)


def load_model(
    variant: str = "insertion", rigid_pads: bool = False, hole: ClearanceHole | None = None
) -> tuple[mujoco.MjModel, ModelIndex]:
    """Compile a scene variant and resolve its ids."""
    model = build_spec(variant, rigid_pads, hole=hole).compile()
    return model, ModelIndex.build(model, variant)


def camera_names(variant: str = "insertion") -> list[str]:
    """Names of the scene's cameras (for validating a --camera choice)."""
    model = build_spec(variant).compile()
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]


def _inertia_zz(model: mujoco.MjModel, body: int) -> float:
    r9 = np.zeros(9)
    mujoco.mju_quat2Mat(r9, model.body_iquat[body])
    R = r9.reshape(3, 3)
    return float((R @ np.diag(model.body_inertia[body]) @ R.T)[2, 2])


def _subtree_bodies(model: mujoco.MjModel, root: int, stop: set[int]) -> list[int]:
    out = [root]
    for b in range(model.nbody):
        p = b
        while p not in (0, root) and p not in stop:
            p = int(model.body_parentid[p])
        if b != root and p == root and b not in stop:
            out.append(b)
    return out


def truth_params(model: mujoco.MjModel, with_payload: bool = True) -> RobotParams:
    """The analytic parameter set of the compiled MJCF: the controller's exact model.

    The carrier body is lumped with the hole fixture (pads at qpos0) into one rigid carrier;
    positions are read in the parent frames (paper axes coincide with MuJoCo's body x, y).
    """
    name = lambda n: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n)  # noqa: E731
    carrier, links, plug = name("carrier"), [name(f"link{i}") for i in (1, 2, 3)], name("plug")
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    fixture = _subtree_bodies(model, carrier, stop={links[0]})
    # Composite carrier in the carrier frame (carrier starts at the origin with zero attitude).
    m = sum(float(model.body_mass[b]) for b in fixture)
    com_w: np.ndarray = sum((float(model.body_mass[b]) * data.xipos[b, :2] for b in fixture), np.zeros(2)) / m
    I = 0.0
    for b in fixture:
        r = data.xipos[b, :2] - com_w
        I += _inertia_zz(model, b) + float(model.body_mass[b]) * float(r @ r)
    o1 = model.body_pos[links[0], :2]
    L0 = float(np.hypot(*o1))
    if abs(o1[0]) > 1e-12:
        raise ValueError("joint 1 must lie on the carrier's +y axis (paper, eq. 4)")
    carrier_p = BodyParams(mass=m, inertia=I, com=(float(com_w[0]), float(com_w[1])), length=L0)

    def body(b: int, child_pos: np.ndarray) -> BodyParams:
        return BodyParams(
            mass=float(model.body_mass[b]),
            inertia=_inertia_zz(model, b),
            com=(float(model.body_ipos[b, 0]), float(model.body_ipos[b, 1])),
            length=float(child_pos[1]),
        )

    link_p = (
        body(links[0], model.body_pos[links[1]]),
        body(links[1], model.body_pos[links[2]]),
        body(links[2], model.body_pos[plug]),
    )
    tip = model.site_pos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "plug_tip")]
    payload = body(plug, tip)
    params = RobotParams(carrier=carrier_p, links=link_p, payload=payload, tool_length=float(tip[1]))
    return params if with_payload else params.without_payload()
