"""What the directory knows, as plain frozen values (no protobuf in the tools' way)."""

from __future__ import annotations

from dataclasses import dataclass

from vind.msg.directory import NodeInfo, PublisherInfo, TopicInfo

__all__ = ["NodeEntry", "PublicationEntry", "PublisherEntry", "TopicEntry"]


@dataclass(frozen=True, slots=True)
class PublisherEntry:
    """A publisher of a topic: where to connect and whom to expect.

    Attributes:
        node: node name; instance: the node's instance (random per start).
        host, pid: where it runs.
        endpoint: where to connect.
        message_type: full protobuf name of what it publishes.
        secure: CURVE on its socket.
        public_key: Z85 public key it authenticated with at the directory ("" in plain mode).
    """

    node: str
    instance: int
    host: str
    pid: int
    endpoint: str
    message_type: str
    secure: bool = False
    public_key: str = ""

    @staticmethod
    def from_proto(pb: PublisherInfo) -> PublisherEntry:
        return PublisherEntry(
            pb.node,
            pb.instance,
            pb.host,
            pb.pid,
            pb.endpoint,
            pb.message_type,
            pb.secure,
            pb.public_key,
        )


@dataclass(frozen=True, slots=True)
class TopicEntry:
    """A topic: its publishers, subscribers and (if asked for) the schema of its type.

    Attributes:
        topic: the name.
        message_type: the publishers' type ("" if none publishes; the first one if they differ).
        publishers: who publishes it, where.
        subscribers: names of the nodes subscribed.
        schema: serialized ``FileDescriptorSet`` of ``message_type`` (None if not asked for).
    """

    topic: str
    message_type: str
    publishers: tuple[PublisherEntry, ...]
    subscribers: tuple[str, ...]
    schema: bytes | None = None

    @staticmethod
    def from_proto(pb: TopicInfo, schemas: dict[str, bytes] | None = None) -> TopicEntry:
        pubs = tuple(PublisherEntry.from_proto(p) for p in pb.publishers)
        mtype = pubs[0].message_type if pubs else ""
        schema = None if schemas is None else schemas.get(mtype)
        return TopicEntry(pb.topic, mtype, pubs, tuple(pb.subscribers), schema)


@dataclass(frozen=True, slots=True)
class PublicationEntry:
    topic: str
    message_type: str
    endpoint: str


@dataclass(frozen=True, slots=True)
class NodeEntry:
    """A registered node.

    Attributes:
        name, host, pid, instance: who and where.
        publications: (topic, type, endpoint) of each topic it publishes.
        subscriptions: topics it subscribes to.
        secure: CURVE on its data sockets; public_key: its Z85 key.
        age_s: since its last full registration; expires_in_s: until its TTL runs out.
        authenticated_as: CURVE identity at the directory ("" in plain mode).
    """

    name: str
    host: str
    pid: int
    instance: int
    publications: tuple[PublicationEntry, ...]
    subscriptions: tuple[str, ...]
    secure: bool
    public_key: str
    age_s: float
    expires_in_s: float
    authenticated_as: str

    @staticmethod
    def from_proto(pb: NodeInfo) -> NodeEntry:
        r = pb.registration
        return NodeEntry(
            r.name,
            r.host,
            r.pid,
            r.instance,
            tuple(PublicationEntry(p.topic, p.message_type, p.endpoint) for p in r.publications),
            tuple(r.subscriptions),
            r.secure,
            r.public_key,
            pb.age_s,
            pb.expires_in_s,
            pb.authenticated_as,
        )
