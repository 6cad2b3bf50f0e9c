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
    "StateBlockEncoder",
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
    StateField("X_c", "pose4", "the testbed's compliant reference pose, what the spec is judged on [rad, m, m, rad]"),
    StateField("X", "pose4", "actual task pose [rad, m, m, rad]"),
    StateField("e", "pose4", "tracking error X_d - X [rad, m, m, rad]"),
    StateField("e_c", "pose4", "compliant tracking error X_c - X, the testbed's X_c [rad, m, m, rad]"),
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
    StateField("F_meas_sensed", "double", "the wrist force the controller was given, along the hole axis [N]"),
    StateField("q_sensed", "repeated", "joint angles the controller was given [rad]"),
    StateField("qd_sensed", "repeated", "joint rates the controller was given [rad/s]"),
    StateField("wrist_force", "repeated", "true wrist force (fx, fy), sensor frame [N]"),
    StateField("wrist_force_sensed", "repeated", "wrist force (fx, fy) the controller was given [N]"),
    StateField("tau_cmd", "repeated", "commanded joint torques (before the actuators) [N·m]"),
    StateField("contact_state", "int", "clearance hole: 0 free, 1 one-point, 2 two-point, 3 jammed (-1: pad hole)"),
    StateField("e_F", "double", "measured force error F_yd - F_meas along the hole axis [N]"),
    StateField("contact", "string", "clearance hole: contact_state by name (free, one-point, two-point, jammed; n/a)"),
    StateField("contact_norm", "double", "magnitude of the net contact force on the plug (the force limit's) [N]"),
    StateField("force_limit", "double", "the scenario's limit on the net contact force [N]"),
    StateField("wrist_torque", "double", "true wrist torque on the plug, counter-clockwise [N·m]"),
    StateField("X_c_reported", "pose4", "compliant reference the controller reported (zeros: none) [rad, m, m, rad]"),
    StateField("plug_lateral", "double", "the tip's lateral offset from the hole axis [m]"),
    StateField("plug_tilt", "double", "the plug axis's tilt from the hole axis, clockwise [rad]"),
    StateField("in_hole", "int", "1 while the tip is in the hole (below the mouth, between the walls), else 0"),
    StateField("F_lock", "double", "the hole lock's force on the plug along the hole axis (0 unlocked) [N]"),
    StateField("F_resist", "double", "the hole's whole resistance on the plug along its axis: contact and lock [N]"),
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


def _varint(v: int) -> bytes:
    """Protobuf base-128 varint of a non-negative int (int32 negatives take the 10-byte form)."""
    if v < 0:
        v += 1 << 64
    out = bytearray()
    while True:
        b, v = v & 0x7F, v >> 7
        if not v:
            out.append(b)
            return bytes(out)
        out.append(b | 0x80)


def _key(number: int, wire_type: int) -> bytes:
    return _varint(number << 3 | wire_type)


class StateBlockEncoder:
    """Serialises a block of states at once: the same ``spacerobot.State`` wire format as :class:`StateEncoder`.

    The numeric fields of a block (doubles, ``pose4``, packed ``repeated``) have a fixed size, so they are laid
    out as one numpy record array with the protobuf keys as constant bytes and filled column by column;
    per message only the timestamp, the ints and the strings (memoised per value) are appended. Unlike the
    official serialiser it writes zero-valued numbers too (a proto3 reader takes an explicit zero as the
    default, so the decoded messages are equal), and it puts the timestamp and the variable fields after the
    fixed ones (protobuf readers accept fields in any order). ``tests/test_runlog.py`` checks both encoders
    decode to equal messages.

    Args:
        fields: the schema (default :data:`STATE_FIELDS`).
        lengths: the fixed length of every ``repeated`` field.
    """

    def __init__(self, fields: Sequence[StateField] = STATE_FIELDS, lengths: Mapping[str, int] | None = None) -> None:
        _validate(fields)
        self.fields = tuple(fields)
        lengths = dict(lengths or {})
        names: list[str] = []
        formats: list[Any] = []
        self._consts: list[tuple[str, np.ndarray]] = []
        self._cols: list[tuple[str, str, int | None]] = []  # (dtype field, state field, column or None)
        self._var: list[tuple[str, str, bytes, dict]] = []  # (state field, kind, protobuf key, value -> bytes)

        def const(b: bytes) -> None:
            name = f"_k{len(names)}"
            names.append(name)
            formats.append(("u1", (len(b),)))
            self._consts.append((name, np.frombuffer(b, dtype=np.uint8)))

        def value(field: str, col: int | None, count: int = 1) -> None:
            name = f"_v{len(names)}"
            names.append(name)
            formats.append(("<f8", (count,)) if count > 1 else "<f8")
            self._cols.append((name, field, col))

        for number, f in enumerate(self.fields, start=2):
            if f.kind == "double":
                const(_key(number, 1))
                value(f.name, None)
            elif f.kind == "pose4":
                const(_key(number, 2) + _varint(4 * 9))
                for j in range(4):
                    const(_key(j + 1, 1))
                    value(f.name, j)
            elif f.kind == "repeated":
                if f.name not in lengths:
                    raise ValueError(f"repeated state field {f.name!r} needs a fixed length for block encoding")
                n = int(lengths[f.name])
                const(_key(number, 2) + _varint(8 * n))
                value(f.name, -1, n)
            else:
                self._var.append((f.name, f.kind, _key(number, 0 if f.kind == "int" else 2), {}))
        self.dtype = np.dtype({"names": names, "formats": formats})
        self._ts_key = _key(1, 2)
        self._sec_memo: dict[int, bytes] = {}

    def _timestamp(self, t_ns: int) -> bytes:
        sec, nanos = divmod(t_ns, 1_000_000_000)
        s = self._sec_memo.get(sec)
        if s is None:
            s = self._sec_memo[sec] = b"\x08" + _varint(sec) if sec else b""
        body = s + (b"\x10" + _varint(nanos) if nanos else b"")
        return self._ts_key + _varint(len(body)) + body

    def encode(self, t_ns: Sequence[int], columns: Mapping[str, Any]) -> list[bytes]:
        """One payload per time stamp; ``columns`` holds every schema field as a column of ``len(t_ns)`` values
        (scalars: (n,); pose4: (n, 4); repeated: (n, length); int and string: any sequence)."""
        n = len(t_ns)
        rec = np.empty(n, dtype=self.dtype)
        for name, const_bytes in self._consts:
            rec[name] = const_bytes
        for name, field, col in self._cols:
            v = np.asarray(columns[field], dtype=float)
            rec[name] = v if col is None or col < 0 else v[:, col]
        raw = rec.tobytes()
        size = self.dtype.itemsize
        var = []
        for field, kind, key, memo in self._var:
            parts = []
            for v in columns[field]:
                b = memo.get(v)
                if b is None:
                    if kind == "int":
                        b = key + _varint(int(v)) if int(v) else b""
                    else:
                        data = str(v).encode()
                        b = key + _varint(len(data)) + data if data else b""
                    memo[v] = b
                parts.append(b)
            var.append(parts)
        ts = self._timestamp
        if var:
            tails = [b"".join(p) for p in zip(*var)]
            return [raw[i * size : (i + 1) * size] + ts(int(t)) + tails[i] for i, t in enumerate(t_ns)]
        return [raw[i * size : (i + 1) * size] + ts(int(t)) for i, t in enumerate(t_ns)]
