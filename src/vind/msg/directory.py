"""Protobuf messages of the directory protocol (``vind.v1.directory``), for the transport.

``vind.msg`` is the only package that imports generated code; the transport's directory server
and client use these classes through this module.
"""

from vind.v1.directory_pb2 import (
    DIRECTORY_EVENT_KIND_NODE_CHANGED,
    DIRECTORY_EVENT_KIND_NODE_DOWN,
    DIRECTORY_EVENT_KIND_NODE_UP,
    DIRECTORY_EVENT_KIND_UNSPECIFIED,
    DirectoryEvent,
    DirectoryEventKind,
    DirectoryReply,
    DirectoryRequest,
    ListNodes,
    Lookup,
    NodeInfo,
    NodeRegistration,
    Ping,
    Publication,
    PublisherInfo,
    Refresh,
    SchemaInfo,
    TopicInfo,
    Unregister,
)

__all__ = [
    "DIRECTORY_EVENT_KIND_NODE_CHANGED",
    "DIRECTORY_EVENT_KIND_NODE_DOWN",
    "DIRECTORY_EVENT_KIND_NODE_UP",
    "DIRECTORY_EVENT_KIND_UNSPECIFIED",
    "DirectoryEvent",
    "DirectoryEventKind",
    "DirectoryReply",
    "DirectoryRequest",
    "ListNodes",
    "Lookup",
    "NodeInfo",
    "NodeRegistration",
    "Ping",
    "Publication",
    "PublisherInfo",
    "Refresh",
    "SchemaInfo",
    "TopicInfo",
    "Unregister",
]
