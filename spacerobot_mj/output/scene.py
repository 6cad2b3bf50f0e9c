"""The robot drawn for Foxglove's 3D panel: MJCF geoms as ``foxglove.SceneEntity`` primitives, bodies as frames.

One frame-locked entity per body (``id`` = ``frame_id`` = body name, the world body is ``"world"``), its
primitives in body coordinates, so the entities only need to be published about once a second while
``/tf`` (``foxglove.FrameTransforms``) moves them. The frame tree is the MJCF's body tree (``world -> carrier ->
link1 -> link2 -> link3 -> plug``, ``carrier -> hole -> pad_left, pad_right``): each transform is a body's pose in its
parent body's frame, so a viewer draws the kinematic chain. Geoms of the drawn groups (visual 2,
collision 3: :data:`spacerobot_mj.output.camera.DRAWN_GROUPS`, as on the video) are drawn; MuJoCo geom -> Foxglove
primitive:

- box -> cube (size = full extents [m]);
- sphere, ellipsoid -> sphere (size = diameters [m]);
- cylinder -> cylinder (Foxglove's cylinders run along local z, like MuJoCo's);
- capsule -> cylinder + two end spheres;
- mesh -> triangle list (its faces, in the geom's frame: the clearance hole's chamfered walls).

Colour: the geom's ``rgba`` if it differs from MuJoCo's default, otherwise its material's (the MJCF rule); a
near-white colour (the arm's links) is drawn as :data:`ON_LIGHT` instead, so that the links stand out on the
viewer's light background as they do on the video's dark one.
Other geom types (plane, heightfield, SDF) are skipped with a warning.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from .camera import DRAWN_GROUPS

if TYPE_CHECKING:  # the schemas are imported where messages are built: BodyFrames (the run's process) needs none
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from foxglove_schemas_protobuf.Pose_pb2 import Pose
    from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity

__all__ = ["DRAWN_GROUPS", "WORLD_FRAME", "BodyFrames", "body_frame_name", "body_transforms", "scene_entities"]

WORLD_FRAME = "world"
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0], dtype=np.float32)
ON_LIGHT = (0.2, 0.4, 0.7)  # steel blue: what near-white geoms are drawn in
NEAR_WHITE = 0.8  # every RGB channel above this counts as near-white [-]


def body_frame_name(model: mujoco.MjModel, body: int) -> str:
    """The Foxglove frame id of a body: its MJCF name, ``"world"`` for body 0, ``"body<id>"`` if unnamed."""
    if body == 0:
        return WORLD_FRAME
    return mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or f"body{body}"


def _geom_rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    rgba = model.geom_rgba[geom]
    mat = int(model.geom_matid[geom])
    if mat >= 0 and np.array_equal(rgba, _DEFAULT_RGBA):
        return model.mat_rgba[mat]
    return rgba


def _pose(pos: Iterable[float], quat_wxyz: Iterable[float]) -> Pose:
    from foxglove_schemas_protobuf.Pose_pb2 import Pose
    from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

    x, y, z = (float(v) for v in pos)
    w, qx, qy, qz = (float(v) for v in quat_wxyz)
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=qx, y=qy, z=qz, w=w))


def _offset_along_z(pos: np.ndarray, quat: np.ndarray, dz: float) -> np.ndarray:
    """A point ``dz`` [m] along the geom's local z, in body coordinates."""
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, quat)
    return pos + dz * R.reshape(3, 3)[:, 2]


def _add_geom(entity: SceneEntity, model: mujoco.MjModel, geom: int) -> bool:
    """Append the primitives of one geom to a body's entity; False if the geom type is not drawable."""
    from foxglove_schemas_protobuf.Color_pb2 import Color
    from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
    from foxglove_schemas_protobuf.CylinderPrimitive_pb2 import CylinderPrimitive
    from foxglove_schemas_protobuf.SpherePrimitive_pb2 import SpherePrimitive
    from foxglove_schemas_protobuf.TriangleListPrimitive_pb2 import TriangleListPrimitive
    from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

    gtype = int(model.geom_type[geom])
    size = model.geom_size[geom]
    pos, quat = model.geom_pos[geom].copy(), model.geom_quat[geom].copy()
    r, g, b, a = (float(v) for v in _geom_rgba(model, geom))
    if min(r, g, b) > NEAR_WHITE:
        r, g, b = ON_LIGHT
    color = Color(r=r, g=g, b=b, a=a)
    T = mujoco.mjtGeom
    if gtype == T.mjGEOM_BOX:
        sx, sy, sz = (2.0 * float(v) for v in size)
        entity.cubes.append(CubePrimitive(pose=_pose(pos, quat), size=Vector3(x=sx, y=sy, z=sz), color=color))
    elif gtype in (T.mjGEOM_SPHERE, T.mjGEOM_ELLIPSOID):
        d = 2.0 * size if gtype == T.mjGEOM_ELLIPSOID else np.full(3, 2.0 * size[0])
        dx, dy, dz = (float(v) for v in d)
        entity.spheres.append(SpherePrimitive(pose=_pose(pos, quat), size=Vector3(x=dx, y=dy, z=dz), color=color))
    elif gtype in (T.mjGEOM_CYLINDER, T.mjGEOM_CAPSULE):
        d, h = 2.0 * float(size[0]), 2.0 * float(size[1])
        entity.cylinders.append(
            CylinderPrimitive(
                pose=_pose(pos, quat), size=Vector3(x=d, y=d, z=h), bottom_scale=1.0, top_scale=1.0, color=color
            )
        )
        if gtype == T.mjGEOM_CAPSULE:
            for end in (-0.5 * h, 0.5 * h):
                entity.spheres.append(
                    SpherePrimitive(
                        pose=_pose(_offset_along_z(pos, quat, end), quat), size=Vector3(x=d, y=d, z=d), color=color
                    )
                )
    elif gtype == T.mjGEOM_MESH:
        entity.triangles.append(
            TriangleListPrimitive(
                pose=_pose(pos, quat), points=_mesh_points(model, int(model.geom_dataid[geom])), color=color
            )  # fmt: skip
        )
    else:
        return False
    return True


def _mesh_points(model: mujoco.MjModel, mesh: int) -> list:
    """The corners of a mesh's triangles, three per face, in the geom's frame [m] (MuJoCo keeps mesh vertices in
    the frame its geom pose refers to)."""
    from foxglove_schemas_protobuf.Point3_pb2 import Point3

    v0, f0 = int(model.mesh_vertadr[mesh]), int(model.mesh_faceadr[mesh])
    verts = model.mesh_vert[v0 : v0 + int(model.mesh_vertnum[mesh])]
    faces = model.mesh_face[f0 : f0 + int(model.mesh_facenum[mesh])]
    return [Point3(x=float(x), y=float(y), z=float(z)) for x, y, z in verts[faces.reshape(-1)].tolist()]


def scene_entities(model: mujoco.MjModel, groups: Iterable[int] = DRAWN_GROUPS) -> list[SceneEntity]:
    """One frame-locked ``foxglove.SceneEntity`` per body that owns a drawn geom, primitives in body coordinates.

    Args:
        model: the compiled model.
        groups: geom groups to draw (default :data:`DRAWN_GROUPS`: visual 2 and collision 3).

    Returns:
        Entities without timestamps (the writer stamps them at publish time), lifetime 0 (until replaced).
    """
    from foxglove_schemas_protobuf.KeyValuePair_pb2 import KeyValuePair
    from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity

    groups = set(groups)
    entities: dict[int, SceneEntity] = {}
    skipped: list[str] = []
    for geom in range(model.ngeom):
        if int(model.geom_group[geom]) not in groups:
            continue
        body = int(model.geom_bodyid[geom])
        entity = entities.get(body)
        if entity is None:
            name = body_frame_name(model, body)
            entity = SceneEntity(frame_id=name, id=name, frame_locked=True)
            entity.metadata.append(KeyValuePair(key="source", value="mjcf"))
            entities[body] = entity
        if not _add_geom(entity, model, geom):
            skipped.append(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom{geom}")
    if skipped:
        warnings.warn(f"geoms not drawn (unsupported type): {', '.join(skipped)}", stacklevel=2)
    return [entities[b] for b in sorted(entities)]


def _conj_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rows of conj(a) * b (Hamilton product) for unit quaternions (w, x, y, z), ``(n, 4)`` each: the rotation b in
    the frame of a."""
    aw, ax, ay, az = a.T
    bw, bx, by, bz = b.T
    return np.stack(
        [
            aw * bw + ax * bx + ay * by + az * bz,
            aw * bx - ax * bw - ay * bz + az * by,
            aw * by + ax * bz - ay * bw - az * bx,
            aw * bz - ax * by + ay * bx - az * bw,
        ],
        axis=1,
    )


class BodyFrames:
    """Body ids, frame names and parents resolved once; gives the ``parent -> body`` transforms for ``/tf``.

    Args:
        model: the compiled model; every body except the world body gets a frame, its parent the MJCF parent body.
    """

    def __init__(self, model: mujoco.MjModel) -> None:
        self.ids = np.arange(1, model.nbody, dtype=int)
        self.names = tuple(body_frame_name(model, int(b)) for b in self.ids)
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"body frame names are not unique: {self.names}")
        self.parent_ids = np.asarray(model.body_parentid[self.ids], dtype=int)
        self.parents = tuple(body_frame_name(model, int(p)) for p in self.parent_ids)

    def poses(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """World positions ``(n, 3)`` [m] and orientations ``(n, 4)`` (w, x, y, z) of the bodies, copied.

        Requires kinematics to be current (after ``mj_step`` / ``mj_forward`` / ``mj_kinematics``).
        """
        return data.xpos[self.ids], data.xquat[self.ids]

    def local_poses(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """Positions ``(n, 3)`` [m] and orientations ``(n, 4)`` (w, x, y, z) of the bodies in their parents' frames
        (what ``/tf`` carries), from the world poses of :meth:`poses`; kinematics must be current."""
        parent, child = self.parent_ids, self.ids
        R = data.xmat[parent].reshape(-1, 3, 3)  # the parents' orientations (the world body's: the identity)
        pos = np.einsum("nji,nj->ni", R, data.xpos[child] - data.xpos[parent])  # R_parent^T (p - p_parent)
        return pos, _conj_mul(data.xquat[parent], data.xquat[child])

    def transforms(self, data: mujoco.MjData) -> list[FrameTransform]:
        """``foxglove.FrameTransform`` messages (no timestamp) from each body's parent to the body."""
        from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
        from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
        from foxglove_schemas_protobuf.Vector3_pb2 import Vector3

        pos, quat = self.local_poses(data)
        return [
            FrameTransform(
                parent_frame_id=parent,
                child_frame_id=name,
                translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                rotation=Quaternion(x=float(q[1]), y=float(q[2]), z=float(q[3]), w=float(q[0])),
            )
            for name, parent, p, q in zip(self.names, self.parents, pos, quat, strict=True)
        ]


def body_transforms(model: mujoco.MjModel, data: mujoco.MjData) -> list[FrameTransform]:
    """``parent -> body`` transforms of every body (one-off use; loops should keep a :class:`BodyFrames`)."""
    return BodyFrames(model).transforms(data)
