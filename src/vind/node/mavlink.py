"""The ``mavlink`` driver: an autopilot or IMU board speaking MAVLink (ArduPilot, PX4, the
ArduIMU), over a serial device or UDP, decoded with pymavlink.

What a sensor publishes depends on how it is configured:

========================================  ====================================================
sensor                                    MAVLink messages → Vind messages
========================================  ====================================================
``message: imu`` (or Twist3D / Accel3D)   HIGHRES_IMU [m/s², rad/s], SCALED_IMU [mG, mrad/s]
                                          or RAW_IMU (× ``raw_accel_scale`` /
                                          ``raw_gyro_scale``) → Accel3D + Twist3D angular rates
``message: Pose3D``                       ATTITUDE (roll, pitch, yaw) → Pose3D orientation
``producer: gnss`` (Pose2D / Pose3D)      GPS_RAW_INT (or GLOBAL_POSITION_INT with
                                          ``gnss_message``) → local ENU position about the datum
========================================  ====================================================

MAVLink's body frame is forward-right-down and its attitude is relative to north-east-down;
with ``board_frame: frd`` (the default) the driver publishes vectors in forward-left-up and
the attitude relative to east-north-up, Vind's conventions; ``board_frame: flu`` publishes
the vectors as they come (a board already configured so). Either way the sensor's
``extrinsic`` gives the board's mounting on the robot.

Several sensors of one node may name the same ``device`` (an IMU, an attitude and a GNSS
sensor of one autopilot): they share one connection, since a serial port has one reader.

A board that is unplugged is reported and reopened (see :class:`~vind.node.devices.Reconnecting`);
bytes that are not MAVLink, frames with a bad checksum and messages with impossible values are
counted per kind and logged once (:class:`~vind.node.devices.Faults`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from vind.config import Sensor, VindConfig
from vind.errors import ConfigError, MessageError
from vind.geometry import matrix_from_euler_zyx, quat_from_matrix
from vind.msg import MessageKind
from vind.node.devices import (
    Faults,
    GnssFixes,
    Reconnecting,
    StreamPublisher,
    open_link,
    option,
    require,
)

__all__ = [
    "GNSS_MESSAGES",
    "IMU_MESSAGES",
    "MavlinkConnection",
    "MavlinkDriver",
    "make_mavlink_driver",
]

log = logging.getLogger(__name__)

#: IMU messages in order of preference: a board that sends several is read from the best one
#: only, so that one motion is not fused two or three times.
IMU_MESSAGES = ("HIGHRES_IMU", "SCALED_IMU", "RAW_IMU")
GNSS_MESSAGES = ("GPS_RAW_INT", "GLOBAL_POSITION_INT")

_G_M_S2 = 9.80665
#: Unknown accuracy / DOP in GPS_RAW_INT (UINT16_MAX).
_UNKNOWN_U16 = 65535
# NED → ENU (swap x, y; negate z) and FRD → FLU (negate y, z): both are their own inverse
_R_ENU_NED = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
_R_FRD_FLU = np.diag([1.0, -1.0, -1.0])
_FLIP_FRD = np.array([1.0, -1.0, -1.0])

_Listener = Callable[[Any, int], None]


class MavlinkConnection:
    """One device's MAVLink stream, shared by the drivers of one process that name it."""

    def __init__(
        self,
        address: str,
        baud: int,
        reconnect_s: float,
        name: str,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self._mavlink = require("pymavlink.dialects.v20.common", "mavlink")
        link = open_link(address, baud=baud, driver="mavlink")
        self.link = Reconnecting(link, name, reconnect_s, on_error)
        self.faults = Faults(name, on_error)
        self._parser = self._new_parser()
        self._listeners: list[_Listener] = []
        self.received = 0

    def listen(self, listener: _Listener) -> None:
        self._listeners.append(listener)

    def _new_parser(self) -> Any:
        parser = self._mavlink.MAVLink(None)
        # robust parsing: garbage and bad checksums come back as MAVLink_bad_data (counted)
        # instead of exceptions that would lose the rest of the buffer
        parser.robust_parsing = True
        return parser

    def pump(self, now_ns: int) -> None:
        """Read what arrived and hand every decoded message to the listeners."""
        datagrams = self.link.read_datagrams()
        if datagrams is None:  # a byte stream: frames may span reads
            data = self.link.read()
            if data:
                self._parse(data, now_ns)
            return
        for d in datagrams:
            # each datagram holds whole frames: a parser restarted at each loses no frame to
            # a truncated or foreign datagram before it (~6 µs per datagram)
            self._parser = self._new_parser()
            self._parse(d, now_ns)
            left = len(getattr(self._parser, "buf", b"")) - getattr(self._parser, "buf_index", 0)
            if left > 0:
                self.faults("truncated datagram", f"{left} bytes of an unfinished frame")

    def _parse(self, data: bytes, now_ns: int) -> None:
        try:
            messages = self._parser.parse_buffer(data) or []
        except Exception as err:  # pymavlink raises its own MAVError and struct/index errors
            self.faults("undecodable", f"{type(err).__name__}: {err}")
            return
        for m in messages:
            kind = m.get_type()
            if kind == "BAD_DATA":
                self.faults("bad data", str(getattr(m, "reason", "not MAVLink")))
                continue
            self.received += 1
            for listener in self._listeners:
                listener(m, now_ns)

    def close(self) -> None:
        self.link.close()


# one connection per device and process (see the module's docstring)
_CONNECTIONS: dict[str, MavlinkConnection] = {}


def _connection(
    address: str, baud: int, reconnect_s: float, name: str, on_error: Callable[[str], None] | None
) -> MavlinkConnection:
    conn = _CONNECTIONS.get(address)
    if conn is None:
        conn = MavlinkConnection(address, baud, reconnect_s, name, on_error)
        _CONNECTIONS[address] = conn
    return conn


class MavlinkDriver:
    """Publishes one sensor's data from a MAVLink device (options:
    :data:`~vind.node.drivers.MAVLINK`)."""

    def __init__(self, node: Any, sensor: Sensor, options: Mapping[str, Any]) -> None:
        name = sensor.name
        self.sensor = sensor
        address = options.get("device")
        if not isinstance(address, str) or not address:
            raise ConfigError(
                f"sensors.{name}.driver.options.device: expected a serial device path or "
                f"udp://HOST:PORT, got {address!r}"
            )
        path = Path(address.removeprefix("file://"))
        if path.is_file():  # a FIFO is a device; a file of frames has no pace to read them at
            raise ConfigError(
                f"sensors.{name}.driver.options.device: {address} is a file, not a device (a "
                "MAVLink log has no pace for a live driver: record it and use the replay driver)"
            )
        baud = option(options, "baud", 57600, name, int)
        reconnect_s = option(options, "reconnect_s", 1.0, name, float)
        self.system_id: int | None = (
            None if options.get("system_id") is None else option(options, "system_id", 0, name, int)
        )
        frame = str(options.get("board_frame", "frd"))
        if frame not in ("frd", "flu"):
            raise ConfigError(
                f"sensors.{name}.driver.options.board_frame: expected 'frd' or 'flu', got {frame!r}"
            )
        self._frd = frame == "frd"
        self._raw_accel = option(options, "raw_accel_scale", _G_M_S2 * 1e-3, name, float)
        self._raw_gyro = option(options, "raw_gyro_scale", 1e-3, name, float)
        self._uere_m = option(options, "uere_m", 4.0, name, float)
        self.out = StreamPublisher(node, sensor)
        self._gnss: GnssFixes | None = None
        self._handlers: dict[str, Callable[[Any, int], None]] = {}
        if sensor.producer == "gnss":
            self._gnss = GnssFixes.for_sensor(sensor)
            which = str(options.get("gnss_message", "GPS_RAW_INT"))
            if which not in GNSS_MESSAGES:
                raise ConfigError(
                    f"sensors.{name}.driver.options.gnss_message: expected one of "
                    f"{', '.join(GNSS_MESSAGES)}, got {which!r}"
                )
            self._handlers[which] = self._on_gnss
        elif sensor.message in ("imu", "Twist3D", "Accel3D"):
            for m in IMU_MESSAGES:
                self._handlers[m] = self._on_imu
        elif sensor.message == "Pose3D":
            self._handlers["ATTITUDE"] = self._on_attitude
        else:
            raise ConfigError(
                f"sensors.{name}: the mavlink driver publishes imu, Twist3D or Accel3D (IMU "
                f"messages), Pose3D (ATTITUDE) or GNSS positions (producer: gnss), not "
                f"{sensor.message}"
            )
        self._imu_rank = len(IMU_MESSAGES)
        self.conn = _connection(
            address, baud, reconnect_s, f"mavlink {address}", getattr(node, "set_error", None)
        )
        self.conn.listen(self._on_message)

    @property
    def faults(self) -> Faults:
        """The connection's malformed-data counters."""
        return self.conn.faults

    def poll(self, now_ns: int) -> int:
        before = self.out.published
        self.conn.pump(now_ns)
        return self.out.published - before

    @property
    def done(self) -> bool:
        return False  # a device publishes until the node stops

    def close(self) -> None:
        """Close the device (shared: the other sensors on it lose it too, as the node stops)."""
        self.conn.close()
        _CONNECTIONS.pop(self.conn.link.link.address, None)

    def _on_message(self, m: Any, now_ns: int) -> None:
        handler = self._handlers.get(m.get_type())
        if handler is None:
            return
        if self.system_id is not None and m.get_srcSystem() != self.system_id:
            return
        try:
            handler(m, now_ns)
        except MessageError as err:
            self.faults(f"{m.get_type()} values", str(err))

    def _vector(self, x: float, y: float, z: float) -> np.ndarray[Any, np.dtype[np.float64]]:
        v = np.array([x, y, z], dtype=np.float64)
        return v * _FLIP_FRD if self._frd else v

    def _on_imu(self, m: Any, now_ns: int) -> None:
        kind = m.get_type()
        rank = IMU_MESSAGES.index(kind)
        if rank > self._imu_rank:
            return
        if rank < self._imu_rank:
            if self._imu_rank < len(IMU_MESSAGES):
                log.info("%s: IMU read from %s from now on", self.sensor.name, kind)
            self._imu_rank = rank
        if kind == "HIGHRES_IMU":
            acc, gyro = (m.xacc, m.yacc, m.zacc), (m.xgyro, m.ygyro, m.zgyro)
        elif kind == "SCALED_IMU":
            acc = tuple(_G_M_S2 * 1e-3 * v for v in (m.xacc, m.yacc, m.zacc))
            gyro = tuple(1e-3 * v for v in (m.xgyro, m.ygyro, m.zgyro))
        else:
            acc = tuple(self._raw_accel * v for v in (m.xacc, m.yacc, m.zacc))
            gyro = tuple(self._raw_gyro * v for v in (m.xgyro, m.ygyro, m.zgyro))
        a = self._vector(*acc)
        w = self._vector(*gyro)
        nan3 = np.full(3, np.nan)
        self.out.publish(MessageKind.ACCEL3D, now_ns, np.concatenate([a, nan3]))
        self.out.publish(MessageKind.TWIST3D, now_ns, np.concatenate([nan3, w]))

    def _on_attitude(self, m: Any, now_ns: int) -> None:
        angles = (float(m.yaw), float(m.pitch), float(m.roll))
        if not all(np.isfinite(angles)):
            raise MessageError(f"ATTITUDE: non-finite angles {angles}")
        R = matrix_from_euler_zyx(*angles)
        if self._frd:
            R = _R_ENU_NED @ R @ _R_FRD_FLU  # R_enu_flu = R_enu_ned R_ned_frd R_frd_flu
        q = quat_from_matrix(R)
        values = np.concatenate([np.full(3, np.nan), q])
        self.out.publish(MessageKind.POSE3D, now_ns, values)

    def _on_gnss(self, m: Any, now_ns: int) -> None:
        assert self._gnss is not None
        lat, lon = m.lat * 1e-7, m.lon * 1e-7
        if m.get_type() == "GPS_RAW_INT":
            if m.fix_type < 2:  # 0-1: no fix; 2: 2D, 3: 3D, 4+: DGPS / RTK
                self.faults("no fix", f"GPS_RAW_INT fix_type {m.fix_type}")
                return
            # alt_ellipsoid (MAVLink 2) is the WGS-84 height the datum needs; alt is above
            # mean sea level, off by the geoid's undulation (tens of metres, constant locally)
            alt = (m.alt_ellipsoid if getattr(m, "alt_ellipsoid", 0) else m.alt) * 1e-3
            cov = self._gps_covariance(m)
        else:
            alt = m.alt * 1e-3
            cov = None
        full = self.out.covariance(self._gnss.kind)
        values, c, mask = self._gnss.position(
            lat, lon, alt, cov if cov is not None else _enu_block(full)
        )
        self.out.publish(self._gnss.kind, now_ns, values, c, mask)

    def _gps_covariance(self, m: Any) -> np.ndarray[Any, np.dtype[np.float64]] | None:
        h_acc = getattr(m, "h_acc", 0)
        v_acc = getattr(m, "v_acc", 0)
        if h_acc > 0:
            sh = h_acc * 1e-3
            sv = v_acc * 1e-3 if v_acc > 0 else 2.0 * sh
        elif 0 < m.eph < _UNKNOWN_U16:
            sh = m.eph * 1e-2 * self._uere_m
            sv = m.epv * 1e-2 * self._uere_m if 0 < m.epv < _UNKNOWN_U16 else 2.0 * sh
        else:
            return None
        return np.diag([sh * sh, sh * sh, sv * sv])


def _enu_block(
    full: np.ndarray[Any, np.dtype[np.float64]],
) -> np.ndarray[Any, np.dtype[np.float64]]:
    """A configured position covariance as the (3, 3) ENU block (Pose2D: up from east)."""
    out = np.eye(3)
    k = min(3, full.shape[0])
    out[:k, :k] = full[:k, :k]
    if full.shape[0] == 3:  # Pose2D: x, y, yaw; height unused, keep a positive variance
        out[2, :] = 0.0
        out[:, 2] = 0.0
        out[2, 2] = max(full[0, 0], 1.0)
    return out


def make_mavlink_driver(
    node: Any, _config: VindConfig, sensor: Sensor, options: Mapping[str, Any], _start_ns: int
) -> MavlinkDriver:
    """The ``mavlink`` driver of a sensor."""
    return MavlinkDriver(node, sensor, options)
