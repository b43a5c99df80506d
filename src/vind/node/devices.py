"""Byte links to real devices, and what every device driver shares.

A device driver (:mod:`vind.node.mavlink`, :mod:`vind.node.nmea`) reads bytes from a
:class:`Link` on the node's loop, never blocking it, and turns them into Vind messages:

* :func:`open_link` parses a device address: a serial device path (``/dev/ttyUSB0``, read with
  pyserial at ``baud``), ``udp://HOST:PORT`` (a socket bound there, receiving what a board or a
  router sends to it, as MAVLink's ``udpin``), ``tcp://HOST:PORT`` (a client connection, as a
  GNSS receiver's or a NTRIP caster's TCP output) or ``file://PATH`` / a regular file.
* :class:`Reconnecting` keeps a link open: a device that is missing or goes away (a USB cable
  pulled) is reported once, reopened every ``reconnect_s``, and reported again when it is back;
  the driver keeps running meanwhile, and the filter sees the sensor missing through its
  ``timeout_s``.
* :class:`Faults` counts malformed data per kind and logs each kind once with its reason (a
  noisy line would otherwise flood the log), then a summary every so often.
* :class:`GnssFixes` is the GNSS producer of a live driver: fixes (latitude, longitude, height,
  ENU covariance) become local positions about the configured datum, or about the first fix
  when none is configured, with :mod:`vind.observers`' geodetic functions, as ``vind replay``
  does for recorded fixes.

The optional dependencies (pyserial, pymavlink, pynmea2) are the ``devices`` extra; a driver
that needs a missing one says so (:func:`require`).
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import os
import socket
import stat
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from vind.config import Sensor, Stream
from vind.errors import ConfigError, DeviceError, GeometryError, MessageError
from vind.msg import MessageKind, SensorMessage, kind_from_name, sensor_message
from vind.observers import EnuDatum, covariance_enu_from_local_enu, enu_from_geodetic

__all__ = [
    "EXTRA",
    "Faults",
    "FileLink",
    "GnssFixes",
    "Link",
    "Reconnecting",
    "SerialLink",
    "StreamPublisher",
    "TcpLink",
    "UdpLink",
    "device_problem",
    "open_link",
    "option",
    "require",
]

log = logging.getLogger(__name__)

#: The extra that installs the device drivers' dependencies.
EXTRA = "devices"

_READ_SIZE = 65536


def require(module: str, driver: str) -> ModuleType:
    """Import an optional dependency of a device driver.

    Raises:
        ConfigError: the module is not installed (naming the extra that installs it).
    """
    try:
        return importlib.import_module(module)
    except ImportError as err:
        top = module.split(".", maxsplit=1)[0]
        raise ConfigError(
            f"driver {driver!r} needs the Python package {top!r}, which is not installed: "
            f"pip install 'vind[{EXTRA}]' ({err})"
        ) from err


class Link(Protocol):
    """A byte stream from a device; every call returns at once."""

    @property
    def address(self) -> str:
        """The device's address as configured."""
        ...

    def open(self) -> None:
        """Open the device. Raises :class:`~vind.errors.DeviceError` if it is not there."""
        ...

    def read(self) -> bytes:
        """What arrived since the last call (``b""``: nothing). Raises
        :class:`~vind.errors.DeviceError` when the device went away."""
        ...

    def close(self) -> None:
        """Close the device (again: no effect)."""
        ...


class SerialLink:
    """A serial device (a USB adapter, a UART, a pseudo-terminal) read with pyserial."""

    def __init__(self, path: str, baud: int, driver: str) -> None:
        self._path = path
        self._baud = baud
        self._serial = require("serial", driver)
        self._port: Any = None

    @property
    def address(self) -> str:
        return self._path

    def open(self) -> None:
        try:
            # timeout=0: read() returns what is buffered, so the node's loop never waits
            self._port = self._serial.Serial(self._path, self._baud, timeout=0)
        except (OSError, self._serial.SerialException) as err:
            raise DeviceError(f"{self._path}: cannot open the serial device: {err}") from err

    def read(self) -> bytes:
        port = self._port
        if port is None:
            raise DeviceError(f"{self._path}: not open")
        try:
            data = bytes(port.read(max(1, port.in_waiting)))
        except (OSError, self._serial.SerialException) as err:
            raise DeviceError(f"{self._path}: the device went away: {err}") from err
        return data

    def close(self) -> None:
        if self._port is not None:
            with contextlib.suppress(OSError, self._serial.SerialException):
                self._port.close()
            self._port = None


def _host_port(address: str, scheme: str) -> tuple[str, int]:
    rest = address[len(scheme) + 3 :]
    host, sep, port = rest.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ConfigError(f"{address!r}: expected {scheme}://HOST:PORT")
    return host or "0.0.0.0", int(port)


class UdpLink:
    """A UDP socket bound at ``udp://HOST:PORT``: what is sent to it, datagram by datagram
    (MAVLink's ``udpin``; a board or mavlink-router sends to this port)."""

    def __init__(self, address: str) -> None:
        self._address = address
        self._host, self._port = _host_port(address, "udp")
        self._sock: socket.socket | None = None

    @property
    def address(self) -> str:
        return self._address

    @property
    def port(self) -> int:
        """The bound port (the configured one, or the one chosen for port 0)."""
        if self._sock is None:
            return self._port
        return int(self._sock.getsockname()[1])

    def open(self) -> None:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            s.bind((self._host, self._port))
        except OSError as err:
            s.close()
            raise DeviceError(f"{self._address}: cannot bind: {err}") from err
        s.setblocking(False)
        self._sock = s

    def read(self) -> bytes:
        return b"".join(self.read_datagrams())

    def read_datagrams(self) -> list[bytes]:
        """What arrived, one item per datagram (a sender puts whole frames in each: a parser
        restarted at each one loses no frame to a truncated one before it)."""
        if self._sock is None:
            raise DeviceError(f"{self._address}: not open")
        out: list[bytes] = []
        while True:
            try:
                out.append(self._sock.recv(_READ_SIZE))
            except BlockingIOError:
                break
            except OSError as err:
                raise DeviceError(f"{self._address}: {err}") from err
        return out

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class TcpLink:
    """A TCP client connection to ``tcp://HOST:PORT`` (a receiver's or a gateway's stream)."""

    def __init__(self, address: str, connect_timeout_s: float = 1.0) -> None:
        self._address = address
        self._host, self._port = _host_port(address, "tcp")
        self._timeout_s = connect_timeout_s
        self._sock: socket.socket | None = None

    @property
    def address(self) -> str:
        return self._address

    def open(self) -> None:
        try:
            s = socket.create_connection((self._host, self._port), timeout=self._timeout_s)
        except OSError as err:
            raise DeviceError(f"{self._address}: cannot connect: {err}") from err
        s.setblocking(False)
        self._sock = s

    def read(self) -> bytes:
        if self._sock is None:
            raise DeviceError(f"{self._address}: not open")
        chunks: list[bytes] = []
        while True:
            try:
                data = self._sock.recv(_READ_SIZE)
            except BlockingIOError:
                break
            except OSError as err:
                raise DeviceError(f"{self._address}: the connection broke: {err}") from err
            if not data:
                if chunks:
                    break
                raise DeviceError(f"{self._address}: the peer closed the connection")
            chunks.append(data)
        return b"".join(chunks)

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None


class FileLink:
    """A file or a named pipe read as a stream; at its end it waits for more (a log being
    written, a FIFO another program feeds)."""

    def __init__(self, path: str) -> None:
        self._path = path
        self._fd: int | None = None

    @property
    def address(self) -> str:
        return self._path

    def open(self) -> None:
        try:
            self._fd = os.open(self._path, os.O_RDONLY | os.O_NONBLOCK)
        except OSError as err:
            raise DeviceError(f"{self._path}: cannot open: {err}") from err

    def read(self) -> bytes:
        if self._fd is None:
            raise DeviceError(f"{self._path}: not open")
        chunks: list[bytes] = []
        while True:
            try:
                data = os.read(self._fd, _READ_SIZE)
            except BlockingIOError:
                break
            except OSError as err:
                raise DeviceError(f"{self._path}: {err}") from err
            if not data:
                break
            chunks.append(data)
        return b"".join(chunks)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _file_path(address: str) -> str | None:
    if address.startswith("file://"):
        return address[len("file://") :]
    with contextlib.suppress(OSError):
        mode = Path(address).stat().st_mode
        if stat.S_ISREG(mode) or stat.S_ISFIFO(mode):
            return address
    return None


def open_link(address: str, *, baud: int, driver: str) -> Link:
    """The link of a device address (not opened yet): ``udp://HOST:PORT``,
    ``tcp://HOST:PORT``, ``file://PATH`` or a regular file / FIFO, else a serial device.

    Raises:
        ConfigError: a malformed address, or pyserial missing for a serial device.
    """
    if not isinstance(address, str) or not address:
        raise ConfigError(f"expected a device address, got {address!r}")
    if address.startswith("udp://"):
        return UdpLink(address)
    if address.startswith("tcp://"):
        return TcpLink(address)
    path = _file_path(address)
    if path is not None:
        return FileLink(path)
    if "://" in address:
        raise ConfigError(
            f"{address!r}: expected a serial device path, udp://HOST:PORT, tcp://HOST:PORT or "
            "file://PATH"
        )
    return SerialLink(address, baud, driver)


def device_problem(address: Any) -> str | None:
    """What is wrong with a device address on this machine now (``None``: it can be opened
    as far as a look without opening it tells): a serial device or a file that is not there.
    Network addresses are not probed (a board may start sending later)."""
    if not isinstance(address, str) or not address:
        return f"expected a device address, got {address!r}"
    if address.startswith(("udp://", "tcp://")):
        try:
            _host_port(address, address[:3])
        except ConfigError as err:
            return str(err)
        return None
    path = address[len("file://") :] if address.startswith("file://") else address
    if "://" in path:
        return (
            f"expected a serial device path, udp://HOST:PORT, tcp://HOST:PORT or file://PATH, "
            f"got {address!r}"
        )
    if not Path(path).exists():
        what = "file" if address.startswith("file://") else "device"
        return f"no {what} {path} on this machine (unplugged? --offline skips this check)"
    if not os.access(path, os.R_OK):
        return f"{path} is not readable by this user (a serial device: join the dialout group)"
    return None


class Reconnecting:
    """Keeps a :class:`Link` open: opens it when due, reports a missing or lost device once per
    outage and retries every ``reconnect_s``.

    Args:
        link: the device.
        name: how the log names it.
        reconnect_s: delay between attempts to open it.
        on_error: called with the reason at every failed attempt and loss (a node's
            ``set_error``: its status says DEGRADED, with the reason, while the device is away).

    Attributes:
        connected: the link is open now.
        outages: how many times the device went away (or was missing at start).
    """

    def __init__(
        self,
        link: Link,
        name: str,
        reconnect_s: float = 1.0,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.link = link
        self.name = name
        self.reconnect_s = reconnect_s
        self.on_error = on_error
        self.connected = False
        self.outages = 0
        self._retry_at = 0.0
        self._reported = False

    def read(self) -> bytes:
        """What arrived (``b""`` while the device is away)."""
        if not self.connected:
            now = time.monotonic()
            if now < self._retry_at:
                return b""
            try:
                self.link.open()
            except DeviceError as err:
                self._retry_at = now + self.reconnect_s
                if self.on_error is not None:
                    self.on_error(f"device missing: {err}")
                if not self._reported:
                    self._reported = True
                    self.outages += 1
                    log.warning(
                        "%s: device missing: %s (retrying every %.1f s)",
                        self.name, err, self.reconnect_s,
                    )  # fmt: skip
                return b""
            self.connected = True
            if self._reported:
                log.warning("%s: device %s is back", self.name, self.link.address)
            else:
                log.info("%s: device %s open", self.name, self.link.address)
            self._reported = False
        try:
            return self.link.read()
        except DeviceError as err:
            self.link.close()
            self.connected = False
            self.outages += 1
            self._reported = True
            self._retry_at = time.monotonic() + self.reconnect_s
            if self.on_error is not None:
                self.on_error(f"device lost: {err}")
            log.warning(
                "%s: device lost: %s (retrying every %.1f s)", self.name, err, self.reconnect_s
            )
            return b""

    def read_datagrams(self) -> list[bytes] | None:
        """A datagram link's datagrams (``[]`` while it is away); ``None`` for a byte stream."""
        if not isinstance(self.link, UdpLink):
            return None
        if not self.connected:
            data = self.read()  # opens it when due
            if not self.connected:
                return []
            return [data] if data else []
        try:
            return self.link.read_datagrams()
        except DeviceError:
            return [self.read()]  # read() reports the loss and schedules the reopening

    def close(self) -> None:
        self.link.close()
        self.connected = False


class Faults:
    """Malformed data of one driver, counted per kind; each kind logged once with its reason.

    Args:
        name: how the log names the driver.
        on_error: called with the first fault of each kind (a node's ``set_error``).

    Attributes:
        counts: kind -> how many.
    """

    def __init__(self, name: str, on_error: Callable[[str], None] | None = None) -> None:
        self.name = name
        self.on_error = on_error
        self.counts: dict[str, int] = {}

    def __call__(self, kind: str, reason: str) -> None:
        n = self.counts.get(kind, 0) + 1
        self.counts[kind] = n
        if n == 1:
            if self.on_error is not None:
                self.on_error(f"{self.name}: malformed data ({kind}): {reason}")
            log.warning(
                "%s: malformed data (%s): %s; dropped (further ones are counted, not logged)",
                self.name, kind, reason,
            )  # fmt: skip

    @property
    def total(self) -> int:
        """Every malformed item so far."""
        return sum(self.counts.values())


@dataclass
class _Out:
    topic: str
    kind: MessageKind
    mask: int
    covariance: NDArray[np.float64]
    publisher: Any


class StreamPublisher:
    """The publishers of a sensor's streams, with each stream's configured mask and covariance
    spread over the message's components, so a driver only supplies values."""

    def __init__(self, node: Any, sensor: Sensor) -> None:
        self.sensor = sensor
        self.published = 0
        self._outs: dict[MessageKind, _Out] = {}
        for stream in sensor.streams:
            kind = kind_from_name(stream.message)
            self._outs[kind] = _Out(
                stream.topic,
                kind,
                stream.mask,
                _full_covariance(kind, stream),
                node.publisher(stream.topic, kind),
            )

    @property
    def kinds(self) -> tuple[MessageKind, ...]:
        """The message kinds this sensor publishes."""
        return tuple(self._outs)

    def covariance(self, kind: MessageKind) -> NDArray[np.float64]:
        """The configured covariance of the stream of ``kind`` (full message dimension)."""
        return self._outs[kind].covariance

    def publish(
        self,
        kind: MessageKind,
        stamp_ns: int,
        values: Sequence[float] | NDArray[np.float64],
        covariance: NDArray[np.float64] | None = None,
        mask: int | None = None,
    ) -> SensorMessage | None:
        """Publish one message on the stream of ``kind`` (no such stream: nothing); NaN values
        clear their mask bits.

        Raises:
            MessageError: the values break the message's rules.
        """
        out = self._outs.get(kind)
        if out is None:
            return None
        msg = sensor_message(
            kind,
            stamp_ns,
            values,
            out.covariance if covariance is None else covariance,
            mask=out.mask if mask is None else mask,
            frame_id=self.sensor.name,
            source_id=self.sensor.name,
        )
        out.publisher.publish(msg)
        self.published += 1
        return msg


def _full_covariance(kind: MessageKind, stream: Stream) -> NDArray[np.float64]:
    comps = kind.spec.components
    full = np.zeros((len(comps), len(comps)))
    index = [comps.index(c) for c in stream.components]
    full[np.ix_(index, index)] = stream.covariance()
    # components the stream does not use still need a valid (positive) variance on the wire
    for i in range(len(comps)):
        if full[i, i] <= 0.0:
            full[i, i] = 1.0
    return full


class GnssFixes:
    """Turns GNSS fixes into local ENU positions (``Pose2D`` or ``Pose3D``) for a sensor with
    ``producer: gnss``.

    Args:
        kind: Pose2D (east, north) or Pose3D (east, north, up).
        name: the sensor, for the log.
        datum: [latitude deg, longitude deg, height m] of the local frame's origin, or ``None``:
            the first valid fix (logged, so that a run can be repeated with the same origin).
    """

    def __init__(self, kind: MessageKind, name: str, datum: Sequence[float] | None) -> None:
        if kind not in (MessageKind.POSE2D, MessageKind.POSE3D):
            raise ConfigError(
                f"sensors.{name}: a GNSS driver publishes Pose2D or Pose3D positions, the "
                f"sensor is configured as {kind.value}"
            )
        self.kind = kind
        self.name = name
        self.datum: EnuDatum | None = (
            EnuDatum(*(float(v) for v in datum)) if datum is not None else None
        )

    @classmethod
    def for_sensor(cls, sensor: Sensor) -> GnssFixes:
        """The producer of a configured sensor: its message kind, ``producer_options.datum``."""
        options = sensor.params.producer_options
        if sensor.message not in ("Pose2D", "Pose3D"):
            raise ConfigError(
                f"sensors.{sensor.name}: a GNSS driver publishes Pose2D or Pose3D positions, "
                f"the sensor is configured as {sensor.message}"
            )
        kind = kind_from_name(sensor.message)
        return cls(kind, sensor.name, options.datum if options is not None else None)

    def position(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_m: float,
        cov_enu_m2: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], int]:
        """(values, covariance, mask) of the message for one fix.

        Args:
            lat_deg, lon_deg, alt_m: WGS-84 latitude, longitude [deg] and ellipsoidal height
                [m].
            cov_enu_m2: (3, 3) position covariance in east, north, up at the fix [m²].

        Raises:
            MessageError: the fix is not a place on the Earth or its covariance is unusable.
        """
        try:
            if self.datum is None:
                self.datum = EnuDatum(float(lat_deg), float(lon_deg), float(alt_m))
                log.warning(
                    "%s: GNSS datum taken from the first fix: [%.8f, %.8f, %.3f] (configure "
                    "producer_options.datum to keep it across runs)",
                    self.name, lat_deg, lon_deg, alt_m,
                )  # fmt: skip
            enu = enu_from_geodetic(lat_deg, lon_deg, alt_m, self.datum)
            cov = covariance_enu_from_local_enu(cov_enu_m2, lat_deg, lon_deg, self.datum)
        except GeometryError as err:
            raise MessageError(f"fix ({lat_deg}, {lon_deg}, {alt_m}): {err}") from err
        if self.kind is MessageKind.POSE2D:
            values = np.array([enu[0], enu[1], np.nan])
            c = np.eye(3)
            c[:2, :2] = cov[:2, :2]
            return values, c, 0b011
        values = np.array([enu[0], enu[1], enu[2], 1.0, 0.0, 0.0, 0.0])
        c = np.eye(6)
        c[:3, :3] = cov
        return values, c, 0b000111


def option(options: Mapping[str, Any], name: str, default: Any, sensor: str, kind: type) -> Any:
    """A driver option converted to ``kind``, or a ConfigError naming it."""
    value = options.get(name, default)
    if kind is bool:  # bool("no") is True: only a YAML boolean is one
        if not isinstance(value, bool):
            raise ConfigError(
                f"sensors.{sensor}.driver.options.{name}: expected true or false, got {value!r}"
            )
        return value
    try:
        return kind(value)
    except (TypeError, ValueError):
        raise ConfigError(
            f"sensors.{sensor}.driver.options.{name}: expected {kind.__name__}, got {value!r}"
        ) from None
