"""The data layer: the six sensor messages, estimates and node status, as numpy and protobuf.

``vind.msg`` is the only place where numpy meets protobuf: the rest of Vind uses
:class:`SensorMessage` and :class:`EstimateData` and the codec functions below. The generated
classes for header-level and status messages are re-exported for the transport.
"""

from vind.msg.batch import MessageBatch, merge_batches, merge_order
from vind.msg.estimate import EstimateData, EstimateFlag, decode_estimate, encode_estimate
from vind.msg.kinds import KIND_SPECS, KindSpec, MessageKind, Quantity, kind_from_name
from vind.msg.registry import (
    MESSAGE_TYPES,
    message_class,
    message_class_from_schema,
    parse_with_schema,
    protobuf_backend,
    require_fast_backend,
    schema_of,
)
from vind.msg.sensor import (
    ClockBase,
    DecodedRows,
    SensorEncoder,
    SensorMessage,
    decode,
    decode_rows,
    encode,
    from_proto,
    proto_class,
    sensor_decoder,
    sensor_message,
    to_proto,
    validate_proto,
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

__all__ = [
    "KIND_SPECS",
    "MESSAGE_TYPES",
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
    "SensorDiagnostics",
    "SensorEncoder",
    "SensorMessage",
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
    "parse_with_schema",
    "proto_class",
    "protobuf_backend",
    "require_fast_backend",
    "schema_of",
    "sensor_decoder",
    "sensor_message",
    "to_proto",
    "validate_proto",
]
