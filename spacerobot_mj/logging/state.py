"""The ``/state`` time-series message: one declarative field list, a protobuf schema built from it at run time.

The schema is written once, in :data:`STATE_FIELDS`; adding a plotted signal is one line there. The
protobuf descriptor is built with ``descriptor_pb2`` (no ``protoc`` step) and compiled into a message class
once; :class:`StateEncoder` reuses one message instance and resolves every field accessor at construction,
so a per-step ``encode`` does no descriptor or name work.

Every message also carries ``timestamp`` (``google.protobuf.Timestamp``, field 1) equal to the MCAP log
time, so Foxglove's "header stamp" x axis and the receive-time x axis agree.

Field kinds:

- ``double``: one float [SI unit of the signal];
- ``int``: int32;
- ``string``: UTF-8 text;
- ``pose4``: a ``Pose4`` sub-message ``{theta0 [rad], x [m], y [m], theta_t [rad]}``, given as any length-4
  sequence in that order (the paper's task-space pose ``X = [theta0, x_t, y_t, theta_t]``, Liu & Chen 2023);
- ``repeated``: packed repeated double, given as any 1-D sequence (numpy arrays accepted).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory, timestamp_pb2
from google.protobuf.message import Message

__all__ = [
    "FIELD_KINDS",
    "POSE4_FIELDS",
    "STATE_FIELDS",
    "STATE_MESSAGE",
    "STATE_PACKAGE",
    "StateEncoder",
    "StateField",
    "state_file_descriptor",
    "state_message_class",
]

STATE_PACKAGE = "spacerobot"
STATE_MESSAGE = "State"
POSE4_FIELDS = ("theta0", "x", "y", "theta_t")
FIELD_KINDS = ("double", "int", "string", "pose4", "repeated")


@dataclass(frozen=True)
class StateField:
    """One entry of the state schema: a field name and its kind (one of :data:`FIELD_KINDS`)."""

    name: str
    kind: str
    doc: str = ""


# The one place where /state is defined. Order fixes the protobuf field numbers (2, 3, ...; 1 is timestamp):
# append new fields at the end to keep old files decodable with the new schema.
STATE_FIELDS: tuple[StateField, ...] = (
    StateField("t", "double", "simulation time [s]"),
    StateField("stage", "string", "scenario stage name"),
    StateField("stage_index", "int", "scenario stage index"),
    StateField("X_d", "pose4", "desired task pose [rad, m, m, rad]"),
    StateField("X_c", "pose4", "compliant (admittance-modified) reference pose [rad, m, m, rad]"),
    StateField("X", "pose4", "actual task pose [rad, m, m, rad]"),
    StateField("e", "pose4", "tracking error X_d - X [rad, m, m, rad]"),
    StateField("e_c", "pose4", "compliant tracking error X_c - X [rad, m, m, rad]"),
    StateField("F_yd", "double", "desired insertion force along the hole axis [N]"),
    StateField("F_meas", "double", "measured wrist force along the hole axis [N]"),
    StateField("F_virtual", "double", "virtual (admittance) force [N]"),
    StateField("F_friction_target", "double", "friction force the scenario asks of the hole [N]"),
    StateField("F_contact", "double", "ground-truth net contact force on the plug [N]"),
    StateField("plug_depth", "double", "plug tip depth below the hole mouth [m]"),
    StateField("V", "double", "Lyapunov function value [SI, controller-specific]"),
    StateField("W_norm", "repeated", "Frobenius norm of each RBF weight block W_hat_i [-]"),
    StateField("tau", "repeated", "joint torques tau0..tau3 [N·m]"),
    StateField("q", "repeated", "joint angles theta0..theta3 [rad]"),
    StateField("qd", "repeated", "joint rates [rad/s]"),
)

_SCALAR_TYPES = {
    "double": descriptor_pb2.FieldDescriptorProto.TYPE_DOUBLE,
    "int": descriptor_pb2.FieldDescriptorProto.TYPE_INT32,
    "string": descriptor_pb2.FieldDescriptorProto.TYPE_STRING,
}


def _validate(fields: Sequence[StateField]) -> None:
    names = [f.name for f in fields]
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate state field names in {names}")
    for f in fields:
        if f.kind not in FIELD_KINDS:
            raise ValueError(f"state field {f.name!r} has unknown kind {f.kind!r}; valid: {', '.join(FIELD_KINDS)}")
        if f.name == "timestamp" or not f.name.isidentifier():
            raise ValueError(f"state field name {f.name!r} is reserved or not an identifier")


def state_file_descriptor(fields: Sequence[StateField] = STATE_FIELDS) -> descriptor_pb2.FileDescriptorProto:
    """The ``spacerobot/state.proto`` file descriptor (proto3) for a field list."""
    _validate(fields)
    F = descriptor_pb2.FieldDescriptorProto
    fd = descriptor_pb2.FileDescriptorProto(
        name=f"{STATE_PACKAGE}/state.proto",
        package=STATE_PACKAGE,
        syntax="proto3",
        dependency=[timestamp_pb2.DESCRIPTOR.name],
    )
    pose = fd.message_type.add(name="Pose4")
    for i, name in enumerate(POSE4_FIELDS, start=1):
        pose.field.add(name=name, number=i, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    msg = fd.message_type.add(name=STATE_MESSAGE)
    msg.field.add(
        name="timestamp", number=1, type=F.TYPE_MESSAGE, label=F.LABEL_OPTIONAL, type_name=".google.protobuf.Timestamp"
    )
    for number, f in enumerate(fields, start=2):
        if f.kind == "pose4":
            msg.field.add(
                name=f.name,
                number=number,
                type=F.TYPE_MESSAGE,
                label=F.LABEL_OPTIONAL,
                type_name=f".{STATE_PACKAGE}.Pose4",
            )
        elif f.kind == "repeated":
            msg.field.add(name=f.name, number=number, type=F.TYPE_DOUBLE, label=F.LABEL_REPEATED)
        else:
            msg.field.add(name=f.name, number=number, type=_SCALAR_TYPES[f.kind], label=F.LABEL_OPTIONAL)
    return fd


def state_message_class(fields: Sequence[StateField] = STATE_FIELDS) -> type[Message]:
    """Compile the state schema into a protobuf message class (in a private descriptor pool)."""
    pool = descriptor_pool.DescriptorPool()
    ts = descriptor_pb2.FileDescriptorProto()
    timestamp_pb2.DESCRIPTOR.CopyToProto(ts)
    pool.Add(ts)
    pool.Add(state_file_descriptor(fields))
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(f"{STATE_PACKAGE}.{STATE_MESSAGE}"))


class StateEncoder:
    """Serialises state dicts to ``spacerobot.State`` bytes, reusing one message and pre-resolved accessors.

    Args:
        fields: the schema (default :data:`STATE_FIELDS`).
    """

    def __init__(self, fields: Sequence[StateField] = STATE_FIELDS) -> None:
        self.fields = tuple(fields)
        self.message_class = state_message_class(self.fields)
        self.schema_name = self.message_class.DESCRIPTOR.full_name
        self._msg = self.message_class()
        self._stamp = self._msg.timestamp
        self._names = frozenset(f.name for f in self.fields)
        self._scalars: list[tuple[str, type]] = []
        self._poses: list[tuple[str, Any]] = []
        self._repeated: list[tuple[str, Any]] = []
        cast = {"double": float, "int": int, "string": str}
        for f in self.fields:
            if f.kind == "pose4":
                self._poses.append((f.name, getattr(self._msg, f.name)))
            elif f.kind == "repeated":
                self._repeated.append((f.name, getattr(self._msg, f.name)))
            else:
                self._scalars.append((f.name, cast[f.kind]))

    def schema_data(self) -> bytes:
        """The serialised ``FileDescriptorSet`` (timestamp.proto + state.proto) for the MCAP schema record."""
        fds = descriptor_pb2.FileDescriptorSet()
        timestamp_pb2.DESCRIPTOR.CopyToProto(fds.file.add())
        fds.file.add().CopyFrom(state_file_descriptor(self.fields))
        return fds.SerializeToString()

    def encode(self, t_ns: int, values: Mapping[str, Any]) -> bytes:
        """Serialise one state; ``values`` must hold exactly the schema's field names.

        Args:
            t_ns: message timestamp [ns] (the MCAP log time).
            values: field name -> value (float, int, str, length-4 sequence for pose4, 1-D sequence for repeated).
        """
        if len(values) != len(self._names) or not self._names.issuperset(values):
            self._raise_key_error(values)
        msg = self._msg
        self._stamp.seconds, self._stamp.nanos = divmod(t_ns, 1_000_000_000)
        for name, cast in self._scalars:
            setattr(msg, name, cast(values[name]))
        for name, sub in self._poses:
            v = values[name]
            sub.theta0, sub.x, sub.y, sub.theta_t = v.tolist() if type(v) is np.ndarray else map(float, v)
        for name, rep in self._repeated:
            v = values[name]
            rep[:] = v.tolist() if type(v) is np.ndarray else v
        return msg.SerializeToString()

    def _raise_key_error(self, values: Mapping[str, Any]) -> None:
        missing = sorted(self._names - set(values))
        unknown = sorted(set(values) - self._names)
        raise KeyError(f"state values do not match the schema: missing {missing}, unknown {unknown}")
