"""The middleware: ZeroMQ publishers and subscribers, peer to peer, and the directory service.

Data goes straight from publisher to subscriber (tcp between hosts, ipc or inproc within a host
or a process); the directory only says who publishes what, where. See docs/middleware.md.
"""

from vind.transport.agent import DirectoryAgent
from vind.transport.client import DirectoryClient, DirectoryEvents, DirectoryInfo
from vind.transport.codec import KindOrType, MessageType, message_type
from vind.transport.directory import DirectoryServer
from vind.transport.framing import RawMessage, check_topic
from vind.transport.options import (
    DEFAULT_DIRECTORY_ENDPOINT,
    STATUS_TOPIC,
    DirectoryOptions,
    SecurityOptions,
    TransportKind,
    TransportOptions,
)
from vind.transport.publisher import Publisher
from vind.transport.records import NodeEntry, PublicationEntry, PublisherEntry, TopicEntry
from vind.transport.schemas import SchemaDecoder
from vind.transport.security import CurveContext, KeyInfo, Keyring, generate_keys, list_keys
from vind.transport.stats import StreamStats
from vind.transport.subscriber import Connection, Subscriber

__all__ = [
    "DEFAULT_DIRECTORY_ENDPOINT",
    "STATUS_TOPIC",
    "Connection",
    "CurveContext",
    "DirectoryAgent",
    "DirectoryClient",
    "DirectoryEvents",
    "DirectoryInfo",
    "DirectoryOptions",
    "DirectoryServer",
    "KeyInfo",
    "Keyring",
    "KindOrType",
    "MessageType",
    "NodeEntry",
    "PublicationEntry",
    "Publisher",
    "PublisherEntry",
    "RawMessage",
    "SchemaDecoder",
    "SecurityOptions",
    "StreamStats",
    "Subscriber",
    "TopicEntry",
    "TransportKind",
    "TransportOptions",
    "check_topic",
    "generate_keys",
    "list_keys",
    "message_type",
]
