"""The run's foxglove-sdk channels, shared by the MCAP file (:mod:`.mcap_log`) and the live view (:mod:`.live`):
their topics, their schemas, and foxglove-sdk's own log.

The file and the server hang on one :class:`foxglove.Context`, which hands back its existing channel for the same
topic, encoding, schema and metadata: a live view made before the run's log (it makes its channels before its
server starts) and the log get the same channels when both take their schemas from :func:`channel_schemas`.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from typing import Any

import foxglove
from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from mcap_protobuf.schema import build_file_descriptor_set

from .state_message import STATE_FIELDS, StateEncoder, StateField

__all__ = ["COMPANION_TOPICS", "TOPICS", "capture_sdk_log", "channel_schemas", "message_schema", "topic_of"]

TOPICS = {"tf": "/tf", "scene": "/scene", "state": "/state", "log": "/log", "camera": "/camera"}
#: optional companions of a topic, same schema: /state every 10 ms and every 20 ms (the run sink writes them)
COMPANION_TOPICS = {"state_100hz": "/state_100hz", "state_50hz": "/state_50hz"}


def topic_of(key: str) -> str:
    """The topic of a channel key of :data:`TOPICS` or :data:`COMPANION_TOPICS`."""
    return TOPICS.get(key) or COMPANION_TOPICS[key]


def message_schema(message_class: Any) -> foxglove.Schema:
    """The foxglove-sdk schema of a protobuf message class (its FileDescriptorSet)."""
    data = build_file_descriptor_set(message_class).SerializeToString()
    return foxglove.Schema(name=message_class.DESCRIPTOR.full_name, encoding="protobuf", data=data)


def channel_schemas(state_fields: Sequence[StateField] = STATE_FIELDS) -> dict[str, foxglove.Schema]:
    """The schema of every channel a run logs, by key (:data:`TOPICS`, :data:`COMPANION_TOPICS`)."""
    state = StateEncoder(state_fields)
    state_schema = foxglove.Schema(name=state.schema_name, encoding="protobuf", data=state.schema_data())
    classes = {"tf": FrameTransforms, "scene": SceneUpdate, "log": Log, "camera": CompressedVideo}
    return {key: state_schema if key not in classes else message_schema(classes[key])
            for key in (*TOPICS, *COMPANION_TOPICS)}  # fmt: skip


class _Captured(logging.Handler):
    """foxglove-sdk's per-message write complaints (logger ``foxglove``): kept, not printed; the error itself is
    raised at the next flush or close."""

    def __init__(self) -> None:
        super().__init__(logging.WARNING)
        self.last = ""

    def emit(self, record: logging.LogRecord) -> None:
        self.last = record.getMessage()


_CAPTURED: list[_Captured] = []


def capture_sdk_log() -> None:
    """Route foxglove-sdk's log to :class:`_Captured` (once per process, when the first log or live view is
    opened)."""
    if _CAPTURED:
        return
    handler = _Captured()
    logger = logging.getLogger("foxglove")
    logger.addHandler(handler)
    logger.propagate = False
    foxglove.set_log_level("WARNING")
    _CAPTURED.append(handler)
