"""Loading the spatial robot's scene, its variants, and its names resolved once (``models/spatial_robot``).

Variants of the one robot file (``spatial_robot.xml``, written from the parameter set by
:mod:`spacerobot_mj.sim.spatial_mjcf`), made with MjSpec:

- ``insertion``: the plug is rigidly held by the gripper (a child body, no joint);
- ``extraction``: the plug leaves the gripper and becomes a child of the carrier on release joints (three
  slides and a ball joint: no Euler-angle singularity), its zero pose in the hole with the tip
  ``EXTRACTION_DEPTH_M`` deep; a weld equality ``grasp`` gripper-plug is off until :func:`close_grasp` locks
  the relative pose of that instant. The plug's coordinates are then relative to the slowly turning carrier:
  as a child of the gripper on the same joints (tried first), they follow the arm while the plug waits in the
  hole, and 5 s of arm motion lost 3.9e-7 kg m/s of linear momentum under RK4 and let the plug slide 7 mm
  (here: 6.7e-10, 0.3 um; tests/test_spatial_contact.py). The wrist force/torque sensor sits on the
  (massless) gripper body, so it reads the force the hand exerts on the plug in both variants: through the
  gripper-plug attachment (insertion) or the weld (extraction; MuJoCo's ``cfrc_ext`` holds weld forces);
- ``rigid_pads=True`` removes the pads' slide joints and clamps (the rigid-body dynamics tests: the pads are
  then part of the carrier, as the controllers' model lumps them).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..model.spatial_params import ARM_JOINTS
from .mjcf import _id

__all__ = [
    "PAD_NAMES",
    "ROBOT_ACTUATORS",
    "SPATIAL_SCENE_XML",
    "SpatialIndex",
    "build_spatial_spec",
    "close_grasp",
    "load_spatial_model",
    "momentum",
    "place_plug_at_gripper",
    "place_plug_in_hole",
]

_MODELS = Path(os.environ.get("SPACEROBOT_MJ_MODELS", Path(__file__).resolve().parents[2] / "models"))
SPATIAL_SCENE_XML = _MODELS / "spatial_robot" / "scene.xml"
ATTITUDE_ACTUATORS = ("tau0_x", "tau0_y", "tau0_z")
ARM_ACTUATORS = tuple(f"tau{i}" for i in range(1, 7))
ROBOT_ACTUATORS = ATTITUDE_ACTUATORS + ARM_ACTUATORS
RELEASE_SLIDES = ("release_x", "release_y", "release_z")
RELEASE_BALL = "release_ball"
GRASP = "grasp"
GRASP_SOLREF = (0.005, 1.0)  # [s], [-]: the planar grasp's joint equalities (sim/mjcf.py)
GRASP_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)  # [-] a hard weld (dmin, dmax 0.99, 0.999; MuJoCo default 0.9, 0.95)
VARIANTS = ("insertion", "extraction")
PAD_NAMES = ("pad_left", "pad_right", "pad_back", "pad_front")  # bodies, joints, geoms; clamps are clamp_<side>
EXTRACTION_DEPTH_M = 0.05  # [m] the plug tip's depth at the release joints' zero (Liu & Chen 2023, 5.3: y = -0.05)


def build_spatial_spec(
    variant: str = "insertion", rigid_pads: bool = False, scene: Path | None = None
) -> mujoco.MjSpec:
    """The MjSpec of a variant of the spatial scene (module docstring)."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown spatial model variant {variant!r}; valid: {', '.join(VARIANTS)}")
    spec = mujoco.MjSpec.from_file(str(scene or SPATIAL_SCENE_XML))
    if variant == "extraction":
        plug = _move_plug_to_carrier(spec)
        for name, axis in zip(RELEASE_SLIDES, ([1, 0, 0], [0, 1, 0], [0, 0, 1])):
            plug.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
        plug.add_joint(name=RELEASE_BALL, type=mujoco.mjtJoint.mjJNT_BALL)
        spec.add_equality(
            name=GRASP,
            type=mujoco.mjtEq.mjEQ_WELD,
            name1="gripper",
            name2="plug",
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            active=False,
            solref=list(GRASP_SOLREF),
            solimp=list(GRASP_SOLIMP),
        )
        for key in spec.keys:  # the plug is the carrier's last child: its joints come last in qpos
            key.qpos = list(key.qpos) + [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    if rigid_pads:
        for pad in PAD_NAMES:
            spec.delete(spec.actuator("clamp_" + pad[4:]))
            spec.delete(spec.joint(pad))
        for key in spec.keys:
            key.qpos = list(key.qpos)[: -len(PAD_NAMES)]
            key.ctrl = list(key.ctrl)[: len(ROBOT_ACTUATORS)]
    return spec


_GEOM_FIELDS = ("type", "size", "fromto", "contype", "conaffinity", "condim", "priority", "friction", "solref",
                "solimp", "solmix", "margin", "gap", "group", "material", "rgba", "density")  # fmt: skip
_SENSOR_FIELDS = ("name", "type", "objtype", "objname", "reftype", "refname", "intprm", "datatype", "needstage",
                  "cutoff", "noise")  # fmt: skip


def _move_plug_to_carrier(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """Re-create the gripper's plug (inertia, geom, tip site; the same settings) as the carrier's last child, its
    frame on the hole axis, tip ``EXTRACTION_DEPTH_M`` below the mouth, +y into the hole (a half turn about x)."""
    old, geom, tip = spec.body("plug"), spec.geom("plug"), spec.site("plug_tip")
    # Deleting the body deletes the sensors on its geom and site: every sensor is re-added in its order.
    sensors = [{f: _copy(getattr(x, f)) for f in _SENSOR_FIELDS} for x in spec.sensors]
    for x in list(spec.sensors):
        spec.delete(x)
    saved = {f: _copy(getattr(geom, f)) for f in _GEOM_FIELDS}
    inertial = {"mass": old.mass, "ipos": _copy(old.ipos), "inertia": _copy(old.inertia), "iquat": _copy(old.iquat)}
    tip_pos, tip_size = _copy(tip.pos), _copy(tip.size)
    spec.delete(old)
    mouth = np.array(spec.body("hole").pos) + np.array(spec.site("hole_mouth").pos)
    pos = mouth + np.array([0.0, float(tip_pos[1]) - EXTRACTION_DEPTH_M, 0.0])
    plug = spec.body("carrier").add_body(name="plug", pos=pos, quat=[0.0, 1.0, 0.0, 0.0], explicitinertial=True,
                                         **inertial)  # fmt: skip
    plug.add_site(name="plug_tip", pos=tip_pos, size=tip_size)
    plug.add_geom(name="plug", **saved)
    for kw in sensors:
        spec.add_sensor(**kw)
    return plug


def _copy(x):
    return x.copy() if hasattr(x, "copy") else x


@dataclass(frozen=True)
class SpatialIndex:
    """Every id and address the spatial simulation uses, resolved at build time. Holds the fields of the
    fixture's index too (:class:`~spacerobot_mj.sim.spatial_friction.SpatialFixtureIndex`)."""

    variant: str
    qpos_free: np.ndarray  # carrier position (3), quaternion (w, x, y, z)
    dof_free: np.ndarray  # carrier linear velocity (world, 3), angular velocity (body, 3)
    qpos_arm: np.ndarray
    dof_arm: np.ndarray
    act_attitude: np.ndarray
    act_arm: np.ndarray
    act_robot: np.ndarray  # attitude (3), then the arm (6)
    act_clamp: np.ndarray
    qpos_pad: np.ndarray
    dof_pad: np.ndarray
    qpos_release: np.ndarray  # extraction: slides (3), ball quaternion (4); else empty
    dof_release: np.ndarray
    eq_grasp: int  # -1 unless extraction
    body_carrier: int
    body_gripper: int
    body_plug: int
    site_o1: int
    site_tip: int
    site_wrist: int
    site_gripper: int
    site_mouth: int
    geom_plug: int
    geom_pads: np.ndarray
    sensor_wrist_force: int
    sensor_wrist_torque: int
    sensor_contact: int
    sensor_pads: np.ndarray
    sensor_tip_in_mouth: int

    @classmethod
    def build(cls, model: mujoco.MjModel, variant: str) -> SpatialIndex:
        O = mujoco.mjtObj
        counts = {O.mjOBJ_JOINT: ("joint", model.njnt), O.mjOBJ_BODY: ("body", model.nbody),
                  O.mjOBJ_SITE: ("site", model.nsite), O.mjOBJ_GEOM: ("geom", model.ngeom),
                  O.mjOBJ_ACTUATOR: ("actuator", model.nu), O.mjOBJ_SENSOR: ("sensor", model.nsensor),
                  O.mjOBJ_EQUALITY: ("equality", model.neq)}  # fmt: skip

        def nid(t: mujoco.mjtObj, n: str) -> int:
            return _id(model, t, n, *counts[t])

        def adrs(names, dof: bool) -> np.ndarray:
            out: list[int] = []
            for n in names:
                j = nid(O.mjOBJ_JOINT, n)
                jt = int(model.jnt_type[j])
                size = ((7, 6), (4, 3), (1, 1), (1, 1))[jt][1 if dof else 0]
                start = int(model.jnt_dofadr[j] if dof else model.jnt_qposadr[j])
                out += range(start, start + size)
            return np.array(out, dtype=int)

        pads = tuple(p for p in PAD_NAMES if mujoco.mj_name2id(model, O.mjOBJ_JOINT, p) >= 0)
        release = (*RELEASE_SLIDES, RELEASE_BALL) if variant == "extraction" else ()

        def sadr(n: str) -> int:
            return int(model.sensor_adr[nid(O.mjOBJ_SENSOR, n)])

        return cls(
            variant=variant,
            qpos_free=adrs(["carrier_free"], False),
            dof_free=adrs(["carrier_free"], True),
            qpos_arm=adrs(ARM_JOINTS, False),
            dof_arm=adrs(ARM_JOINTS, True),
            act_attitude=np.array([nid(O.mjOBJ_ACTUATOR, a) for a in ATTITUDE_ACTUATORS]),
            act_arm=np.array([nid(O.mjOBJ_ACTUATOR, a) for a in ARM_ACTUATORS]),
            act_robot=np.array([nid(O.mjOBJ_ACTUATOR, a) for a in ROBOT_ACTUATORS]),
            act_clamp=np.array([nid(O.mjOBJ_ACTUATOR, "clamp_" + p[4:]) for p in pads], dtype=int),
            qpos_pad=adrs(pads, False),
            dof_pad=adrs(pads, True),
            qpos_release=adrs(release, False),
            dof_release=adrs(release, True),
            eq_grasp=nid(O.mjOBJ_EQUALITY, GRASP) if release else -1,
            body_carrier=nid(O.mjOBJ_BODY, "carrier"),
            body_gripper=nid(O.mjOBJ_BODY, "gripper"),
            body_plug=nid(O.mjOBJ_BODY, "plug"),
            site_o1=nid(O.mjOBJ_SITE, "o1"),
            site_tip=nid(O.mjOBJ_SITE, "plug_tip"),
            site_wrist=nid(O.mjOBJ_SITE, "wrist"),
            site_gripper=nid(O.mjOBJ_SITE, "gripper"),
            site_mouth=nid(O.mjOBJ_SITE, "hole_mouth"),
            geom_plug=nid(O.mjOBJ_GEOM, "plug"),
            geom_pads=np.array([nid(O.mjOBJ_GEOM, p) for p in pads], dtype=int),
            sensor_wrist_force=sadr("wrist_force"),
            sensor_wrist_torque=sadr("wrist_torque"),
            sensor_contact=sadr("plug_contact"),
            sensor_pads=np.array([sadr(p + "_contact") for p in pads], dtype=int),
            sensor_tip_in_mouth=sadr("plug_tip_in_mouth"),
        )


def load_spatial_model(variant: str = "insertion", rigid_pads: bool = False) -> tuple[mujoco.MjModel, SpatialIndex]:
    """Compile a variant of the spatial scene and resolve its ids."""
    model = build_spatial_spec(variant, rigid_pads).compile()
    return model, SpatialIndex.build(model, variant)


def momentum(model: mujoco.MjModel, data: mujoco.MjData, ix: SpatialIndex) -> np.ndarray:
    """Linear momentum of the whole free-floating system [kg m/s], world frame (after ``mj_forward``: under RK4
    ``mj_step`` leaves the derived quantities at a stage)."""
    return model.body_subtreemass[ix.body_carrier] * data.subtree_linvel[ix.body_carrier]


def _quat_of(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).ravel())
    return q


def place_plug_in_hole(model: mujoco.MjModel, data: mujoco.MjData, ix: SpatialIndex, depth: float) -> None:
    """Extraction: set the release joints so that the free plug sits on the hole axis, tip ``depth`` [m] below the
    mouth, at rest, pointing into the hole (its zero pose, moved along the axis); then forward."""
    if ix.variant != "extraction":
        raise ValueError("only the extraction variant has a free plug")
    data.qpos[ix.qpos_release] = [0.0, depth - EXTRACTION_DEPTH_M, 0.0, 1.0, 0.0, 0.0, 0.0]  # slide y: into the hole
    data.qvel[ix.dof_release] = 0.0
    mujoco.mj_forward(model, data)


def place_plug_at_gripper(model: mujoco.MjModel, data: mujoco.MjData, ix: SpatialIndex) -> None:
    """Extraction: set the release joints so that the free plug's frame is the gripper's (the grasp pose), moving with
    the gripper (its velocity from the arm's), then forward. Release slides act along the plug's zero-pose axes, the
    ball turns it about its origin."""
    if ix.variant != "extraction":
        raise ValueError("only the extraction variant has a free plug")
    data.qpos[ix.qpos_release] = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    mujoco.mj_kinematics(model, data)
    R0, p0 = data.xmat[ix.body_plug].reshape(3, 3).copy(), data.xpos[ix.body_plug].copy()
    Rg, pg = data.xmat[ix.body_gripper].reshape(3, 3), data.xpos[ix.body_gripper]
    data.qpos[ix.qpos_release[:3]] = R0.T @ (pg - p0)
    data.qpos[ix.qpos_release[3:]] = _quat_of(R0.T @ Rg)
    mujoco.mj_forward(model, data)
    # the plug's velocity: the gripper's (the release rates that make the two frames move alike)
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacBody(model, data, jp, jr, ix.body_gripper)
    target = np.r_[jp @ data.qvel, jr @ data.qvel]
    data.qvel[ix.dof_release] = 0.0
    mujoco.mj_jacBody(model, data, jp, jr, ix.body_plug)
    J = np.r_[jp, jr]
    rest = J @ data.qvel
    data.qvel[ix.dof_release] = np.linalg.solve(J[:, ix.dof_release], target - rest)
    mujoco.mj_forward(model, data)


def close_grasp(model: mujoco.MjModel, data: mujoco.MjData, ix: SpatialIndex) -> None:
    """Close the extraction grasp: weld the plug to the gripper in their relative pose of this instant. The weld's
    rows are built in the position stage: the caller's next step must run a whole ``mj_step``."""
    if ix.eq_grasp < 0:
        raise ValueError("only the extraction variant has a grasp")
    Rg = data.xmat[ix.body_gripper].reshape(3, 3)
    Rp = data.xmat[ix.body_plug].reshape(3, 3)
    e = model.eq_data[ix.eq_grasp]
    e[0:3] = 0.0  # the weld point: the plug frame's origin (the grasp point)
    e[3:6] = Rg.T @ (data.xpos[ix.body_plug] - data.xpos[ix.body_gripper])
    e[6:10] = _quat_of(Rg.T @ Rp)
    e[11] = 0.0  # a relpose of our own: mj_setConst must not recompute it from qpos0
    data.eq_active[ix.eq_grasp] = 1
