"""The data layer: the seven sensor messages, estimates and node status, as numpy and protobuf.

``vind.msg`` is the only place where numpy meets protobuf: the rest of Vind uses
:class:`SensorMessage` and :class:`EstimateData` and the codec functions below. The generated
classes for header-level and status messages are re-exported for the transport.

By job: :mod:`vind.msg.message` (the message type, the validator, the trusted constructor),
:mod:`vind.msg.proto` (protobuf conversion), :mod:`vind.msg.wire` (the fast wire codec),
:mod:`vind.msg.batch` (columnar batches), :mod:`vind.msg.registry` (schemas by name); layouts
come from :mod:`vind.layouts`.
"""

from typing import TYPE_CHECKING, Any

from vind.msg.batch import MessageBatch, merge_batches, merge_order
from vind.msg.estimate import EstimateData, EstimateFlag, decode_estimate, encode_estimate
from vind.msg.kinds import KIND_SPECS, KindSpec, MessageKind, Quantity, kind_from_name
from vind.msg.message import (
    QUATERNION_NORM_TOLERANCE,
    SYMMETRY_TOLERANCE,
    ClockBase,
    RowVerdict,
    SensorMessage,
    new_message,
    sensor_message,
    validate_rows,
)

if TYPE_CHECKING:
    from vind.msg.proto import SensorProto, from_proto, proto_class, to_proto, validate_proto
    from vind.msg.registry import (
        MESSAGE_TYPES,
        message_class,
        message_class_from_schema,
        parse_with_schema,
        protobuf_backend,
        require_fast_backend,
        schema_of,
    )
    from vind.msg.wire import (
        DecodedRows,
        SensorEncoder,
        decode,
        decode_rows,
        encode,
        sensor_decoder,
    )
    from vind.v1.estimate_pb2 import (
        Estimate,
        FilterDiagnostics,
        Health,
        NodeStatus,
        SensorDiagnostics,
        StreamCounters,
    )
    from vind.v1.header_pb2 import Header

#: the names that need protobuf, and the module each loads from on first use: importing the
#: message types (as the fusion core does) does not load protobuf
_LAZY = {
    **dict.fromkeys(
        ("SensorProto", "from_proto", "proto_class", "to_proto", "validate_proto"), "vind.msg.proto"
    ),
    **dict.fromkeys(
        (
            "MESSAGE_TYPES",
            "message_class",
            "message_class_from_schema",
            "parse_with_schema",
            "protobuf_backend",
            "require_fast_backend",
            "schema_of",
        ),
        "vind.msg.registry",
    ),
    **dict.fromkeys(
        ("DecodedRows", "SensorEncoder", "decode", "decode_rows", "encode", "sensor_decoder"),
        "vind.msg.wire",
    ),
    **dict.fromkeys(
        (
            "Estimate",
            "FilterDiagnostics",
            "Health",
            "NodeStatus",
            "SensorDiagnostics",
            "StreamCounters",
        ),
        "vind.v1.estimate_pb2",
    ),
    "Header": "vind.v1.header_pb2",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'vind.msg' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(__all__)


__all__ = [
    "KIND_SPECS",
    "MESSAGE_TYPES",
    "QUATERNION_NORM_TOLERANCE",
    "SYMMETRY_TOLERANCE",
    "ClockBase",
    "DecodedRows",
    "Estimate",
    "EstimateData",
    "EstimateFlag",
    "FilterDiagnostics",
    "Header",
    "Health",
    "KindSpec",
    "MessageBatch",
    "MessageKind",
    "NodeStatus",
    "Quantity",
    "RowVerdict",
    "SensorDiagnostics",
    "SensorEncoder",
    "SensorMessage",
    "SensorProto",
    "StreamCounters",
    "decode",
    "decode_estimate",
    "decode_rows",
    "encode",
    "encode_estimate",
    "from_proto",
    "kind_from_name",
    "merge_batches",
    "merge_order",
    "message_class",
    "message_class_from_schema",
    "new_message",
    "parse_with_schema",
    "proto_class",
    "protobuf_backend",
    "require_fast_backend",
    "schema_of",
    "sensor_decoder",
    "sensor_message",
    "to_proto",
    "validate_proto",
    "validate_rows",
]
