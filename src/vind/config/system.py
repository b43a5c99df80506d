"""The system-wide sections of a configuration: the system, the directory service, the message
transport, security and the hosts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from vind.config.fields import (
    ENDPOINT_RE,
    Bool,
    ConfigModel,
    HostName,
    Name,
    NonNegativeInt,
    NonNegativeNumber,
    PositiveInt,
    PositiveNumber,
    Text,
    TopicName,
    TransportKind,
)
from vind.config.frozen import FrozenDict
from vind.config.text import show

if TYPE_CHECKING:
    pass

__all__ = ["DirectoryConfig", "HostConfig", "SecurityConfig", "SystemConfig", "TransportConfig"]

# ---------------------------------------------------------------------------------------------
# system-wide sections


class SystemConfig(ConfigModel):
    """The robot or system as a whole."""

    name: Name = Field(
        default="vind", description="Name of the robot/system; tools show it and prefix logs."
    )
    description: Text = Field(default="", description="Free text describing the system.")


class DirectoryConfig(ConfigModel):
    """The directory service: who publishes what, where (soft state with a time-to-live)."""

    endpoint: Text = Field(
        default="tcp://127.0.0.1:5550",
        description="ZeroMQ endpoint of the directory server (tcp://host:port, ipc://, inproc://).",
    )
    ttl_s: PositiveNumber = Field(
        default=3.0, description="Time-to-live of a registration; expired entries are dropped."
    )
    refresh_s: PositiveNumber = Field(
        default=1.0, description="Interval at which nodes refresh their registrations (< ttl_s)."
    )
    request_timeout_s: PositiveNumber = Field(
        default=0.5, description="Timeout of one request to the directory."
    )
    retries: NonNegativeInt = Field(
        default=3, description="Retries of a directory request before giving up."
    )

    @field_validator("endpoint")
    @classmethod
    def _check_endpoint(cls, value: str) -> str:
        _check_endpoint(value)
        return value

    @model_validator(mode="after")
    def _check_refresh(self) -> DirectoryConfig:
        if self.refresh_s >= self.ttl_s:
            raise ValueError(
                f"expected refresh_s < ttl_s, got refresh_s {self.refresh_s!r} >= "
                f"ttl_s {self.ttl_s!r}"
            )
        return self


def _check_endpoint(value: str) -> None:
    match = ENDPOINT_RE.match(value)
    if match is None:
        raise ValueError(
            "expected a ZeroMQ endpoint like 'tcp://127.0.0.1:5550', 'ipc:///tmp/x' or "
            f"'inproc://x', got {show(value)}"
        )
    port = match.group("port")
    if port is not None and not 0 < int(port) <= 65535:
        raise ValueError(f"expected a TCP port in 1..65535, got {port} in {show(value)}")


class TransportConfig(ConfigModel):
    """How messages travel between nodes (ZeroMQ PUB/SUB, peer to peer)."""

    kind: TransportKind = Field(
        default="tcp",
        description="Transport: tcp (across hosts), ipc (one host), inproc (one process).",
    )
    heartbeat_ivl_s: PositiveNumber = Field(
        default=0.5, description="ZMTP heartbeat interval on every socket crossing hosts."
    )
    heartbeat_timeout_s: PositiveNumber = Field(
        default=1.5, description="A peer silent this long is considered gone (>= heartbeat_ivl_s)."
    )
    heartbeat_ttl_s: PositiveNumber = Field(
        default=3.0, description="Time-to-live the remote peer applies to our heartbeats."
    )
    reconnect_ivl_s: PositiveNumber = Field(
        default=0.1, description="First reconnection interval after a lost connection."
    )
    reconnect_ivl_max_s: PositiveNumber = Field(
        default=1.0, description="Upper bound of the reconnection back-off (>= reconnect_ivl_s)."
    )
    send_hwm: PositiveInt = Field(
        default=1000, description="Send high-water mark (messages queued per peer before drops)."
    )
    recv_hwm: PositiveInt = Field(default=1000, description="Receive high-water mark (messages).")
    linger_s: NonNegativeNumber = Field(
        default=0.0, description="How long a closing socket keeps trying to send pending messages."
    )
    ipc_dir: Text = Field(
        default="/tmp/vind", description="Directory of the socket files when kind is ipc."
    )

    @model_validator(mode="after")
    def _check_intervals(self) -> TransportConfig:
        problems = []
        if self.heartbeat_timeout_s < self.heartbeat_ivl_s:
            problems.append(
                f"expected heartbeat_timeout_s >= heartbeat_ivl_s, got "
                f"{self.heartbeat_timeout_s!r} < {self.heartbeat_ivl_s!r}"
            )
        if self.reconnect_ivl_max_s < self.reconnect_ivl_s:
            problems.append(
                f"expected reconnect_ivl_max_s >= reconnect_ivl_s, got "
                f"{self.reconnect_ivl_max_s!r} < {self.reconnect_ivl_s!r}"
            )
        if problems:
            raise ValueError("; ".join(problems))
        return self


class SecurityConfig(ConfigModel):
    """Authentication (ZeroMQ CURVE) and per-topic publishing rights."""

    enabled: Bool = Field(default=False, description="Encrypt and authenticate every connection.")
    keys_dir: Text = Field(
        default="keys",
        description="Directory of the CURVE key pairs, relative to the configuration file.",
    )
    allow: FrozenDict[TopicName, tuple[Name, ...]] = Field(
        default=FrozenDict(),
        description="Topic -> nodes allowed to publish on it; topics not listed are open to all.",
        json_schema_extra={"key": "topic", "example": {"imu0/gyro": ["imu0"]}},
    )
    allow_unlisted: Bool = Field(
        default=True,
        description="false: a topic of the configuration that allow does not list may be "
        "published only by the node the configuration runs it in, and any other topic by "
        "nobody (every node's /vind/status excepted).",
    )
    control: tuple[Name, ...] = Field(
        default=(),
        description="Key names allowed to send every filter's <filter>/set_pose and "
        "<filter>/reset; with security enabled nobody else may (empty: closed).",
        json_schema_extra={"example": ["operator"]},
    )
    subscribers: FrozenDict[TopicName, tuple[Name, ...]] = Field(
        default=FrozenDict(),
        description="Topic -> key names allowed to subscribe to it (enforced by the "
        "publisher); topics not listed are open to every known key.",
        json_schema_extra={"key": "topic", "example": {"ekf0": ["ekf0-viewer"]}},
    )


class HostConfig(ConfigModel):
    """A machine taking part in the system."""

    address: HostName = Field(
        description="Host name or IP address other hosts reach it at.",
        json_schema_extra={"example": "192.168.1.10"},
    )
    description: Text = Field(default="", description="Free text describing the host.")
