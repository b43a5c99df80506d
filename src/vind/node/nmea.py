"""The ``nmea`` driver: a GNSS receiver speaking NMEA 0183, over a serial device, TCP or a file,
parsed with pynmea2, published as local positions by the GNSS producer.

Sentences used (any talker: GP, GN, GL, GA, ...):

* **GGA** — the fix: latitude, longitude, height above mean sea level plus the geoid's
  separation (= the WGS-84 height), fix quality, HDOP. Quality 0 (no fix) is counted and
  dropped.
* **GST** — the receiver's error estimate: σ of latitude, longitude and height [m]. When a
  receiver sends GST, each GGA waits for the GST of its epoch (same UTC time, at most
  ``gst_wait_s``) and its covariance is diag(σ_lon², σ_lat², σ_alt²) in east, north, up.
  Otherwise σ_horizontal = HDOP × ``uere_m`` and σ_up = 2 σ_horizontal, as the ROS
  nmea_navsat_driver does.
* **RMC** — used only by a receiver that sends no GGA: position without height, covariance
  from the sensor's configured noise. Status ``V`` (void) is dropped.

The message is stamped when its sentence arrives (the receiver's UTC time-of-day has no date
and the receiver's latency is the sensor's ``time_offset_s``). A regular file is replayed at
``rate`` × the pace of its sentences' UTC times instead, from ``start_ns`` on; a FIFO or a
``tcp://`` stream is read as it comes.

Lines that are not NMEA, have a bad checksum or hold values that do not parse are counted per
kind and logged once (:class:`~vind.node.devices.Faults`); the driver keeps running.
"""

from __future__ import annotations

import datetime as dt
import logging
import stat
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from vind.config import Sensor, VindConfig
from vind.errors import ConfigError, MessageError
from vind.node.devices import (
    Faults,
    GnssFixes,
    Reconnecting,
    StreamPublisher,
    open_link,
    option,
    require,
)

__all__ = ["Fix", "NmeaDriver", "NmeaParser", "make_nmea_driver"]

log = logging.getLogger(__name__)

_MAX_LINE = 1024  # NMEA 0183 allows 82 characters; a longer "line" is binary noise


@dataclass(frozen=True)
class Fix:
    """One GNSS fix, ready for the GNSS producer.

    Attributes:
        stamp_ns: when its sentence arrived (or its replayed time).
        lat_deg, lon_deg, alt_m: WGS-84 latitude, longitude [deg], ellipsoidal height [m]
            (NaN: not given, RMC).
        cov_enu_m2: (3, 3) east-north-up covariance [m²], or None (use the configured noise).
        time_of_day_s: the receiver's UTC time of day [s].
    """

    stamp_ns: int
    lat_deg: float
    lon_deg: float
    alt_m: float
    cov_enu_m2: NDArray[np.float64] | None
    time_of_day_s: float


@dataclass
class _Pending:
    stamp_ns: int
    tod_s: float
    lat: float
    lon: float
    alt: float
    hdop: float | None


def _tod(t: dt.time | None) -> float:
    if t is None:
        raise ValueError("no UTC time")
    return t.hour * 3600.0 + t.minute * 60.0 + t.second + t.microsecond * 1e-6


class NmeaParser:
    """NMEA 0183 bytes → :class:`Fix` es (see the module's docstring).

    Args:
        faults: where malformed data are counted.
        uere_m: user equivalent range error [m]: σ_horizontal = HDOP × uere_m without GST.
        gst_wait_s: how long a GGA waits for its GST once the receiver was seen sending GST.
        require_checksum: refuse sentences without a checksum.
    """

    def __init__(
        self,
        faults: Faults,
        *,
        uere_m: float = 4.0,
        gst_wait_s: float = 0.5,
        require_checksum: bool = True,
    ) -> None:
        self._nmea = require("pynmea2", "nmea")
        self.faults = faults
        self.uere_m = uere_m
        self.gst_wait_ns = round(gst_wait_s * 1e9)
        self.require_checksum = require_checksum
        self._buffer = b""
        self._pending: _Pending | None = None
        self._gst_seen = False
        self._gga_seen = False
        self._last_gst: tuple[float, NDArray[np.float64]] | None = None
        self.no_fix = 0

    def feed(self, data: bytes, stamp_ns: int) -> list[Fix]:
        """The fixes completed by ``data`` (arrived at ``stamp_ns``)."""
        out: list[Fix] = []
        self._buffer += data
        *lines, self._buffer = self._buffer.split(b"\n")
        if len(self._buffer) > _MAX_LINE:
            self.faults("not NMEA", f"{len(self._buffer)} bytes without a line end")
            self._buffer = b""
        for raw in lines:
            self._line(raw, stamp_ns, out)
        self._flush_stale(stamp_ns, out)
        return out

    def flush(self, now_ns: int) -> list[Fix]:
        """A fix that waited for its GST longer than ``gst_wait_s`` (call when idle)."""
        out: list[Fix] = []
        self._flush_stale(now_ns, out)
        return out

    def _flush_stale(self, now_ns: int, out: list[Fix]) -> None:
        p = self._pending
        if p is not None and now_ns - p.stamp_ns > self.gst_wait_ns:
            out.append(self._from_hdop(p))
            self._pending = None

    def _line(self, raw: bytes, stamp_ns: int, out: list[Fix]) -> None:
        text = raw.strip()
        if not text:
            return
        try:
            line = text.decode("ascii")
        except UnicodeDecodeError:
            self.faults("not NMEA", f"non-ASCII bytes {text[:40]!r}")
            return
        if not line.startswith(("$", "!")):
            self.faults("not NMEA", f"line {line[:40]!r} does not start with $")
            return
        nmea = self._nmea
        try:
            s = nmea.parse(line, check=self.require_checksum)
        except nmea.ChecksumError as err:
            self.faults("bad checksum", f"{line[:60]!r}: {err.args[0]}")
            return
        except nmea.SentenceTypeError:
            return  # a sentence type pynmea2 does not know: not ours to judge
        except nmea.ParseError as err:
            self.faults("unparsable", f"{line[:60]!r}: {err.args[0]}")
            return
        kind = getattr(s, "sentence_type", "")
        try:
            if kind == "GGA":
                self._gga(s, stamp_ns, out)
            elif kind == "GST":
                self._gst(s, out)
            elif kind == "RMC":
                self._rmc(s, stamp_ns, out)
        except (ValueError, TypeError, AttributeError) as err:
            self.faults(f"{kind} values", f"{line[:60]!r}: {err}")

    def _gga(self, s: Any, stamp_ns: int, out: list[Fix]) -> None:
        self._gga_seen = True
        if self._pending is not None:  # its GST never came
            out.append(self._from_hdop(self._pending))
            self._pending = None
        if int(s.gps_qual or 0) == 0 or not s.lat or not s.lon:
            self.no_fix += 1
            return
        alt = float(s.altitude) + float(s.geo_sep or 0.0)
        hdop = float(s.horizontal_dil) if s.horizontal_dil else None
        p = _Pending(stamp_ns, _tod(s.timestamp), float(s.latitude), float(s.longitude), alt, hdop)
        if self._last_gst is not None and self._last_gst[0] == p.tod_s:  # GST came first
            out.append(self._fix(p, self._last_gst[1]))
        elif self._gst_seen:
            self._pending = p
        else:
            out.append(self._from_hdop(p))

    def _gst(self, s: Any, out: list[Fix]) -> None:
        self._gst_seen = True
        sigmas = (s.std_dev_longitude, s.std_dev_latitude, s.std_dev_altitude)
        if any(v is None or v == "" for v in sigmas[:2]):
            raise ValueError("GST without latitude/longitude deviations")
        se, sn = float(sigmas[0]), float(sigmas[1])
        su = float(sigmas[2]) if sigmas[2] not in (None, "") else 2.0 * max(se, sn)
        if not all(np.isfinite(v) and v > 0 for v in (se, sn, su)):
            raise ValueError(f"GST deviations must be positive, got {(se, sn, su)}")
        cov = np.diag([se * se, sn * sn, su * su])
        tod = _tod(s.timestamp)
        self._last_gst = (tod, cov)
        p = self._pending
        if p is not None and p.tod_s == tod:
            out.append(self._fix(p, cov))
            self._pending = None

    def _rmc(self, s: Any, stamp_ns: int, out: list[Fix]) -> None:
        if self._gga_seen:
            return  # GGA carries the same position with its height and quality
        if s.status != "A" or not s.lat or not s.lon:
            self.no_fix += 1
            return
        tod = _tod(s.timestamp)
        out.append(Fix(stamp_ns, float(s.latitude), float(s.longitude), np.nan, None, tod))

    def _from_hdop(self, p: _Pending) -> Fix:
        if p.hdop is None or not p.hdop > 0:
            return self._fix(p, None)
        sh = p.hdop * self.uere_m
        return self._fix(p, np.diag([sh * sh, sh * sh, 4.0 * sh * sh]))

    def _fix(self, p: _Pending, cov: NDArray[np.float64] | None) -> Fix:
        return Fix(p.stamp_ns, p.lat, p.lon, p.alt, cov, p.tod_s)


class NmeaDriver:
    """Publishes a GNSS sensor's positions from an NMEA receiver (options:
    :data:`~vind.node.drivers.NMEA`)."""

    def __init__(
        self, node: Any, sensor: Sensor, options: Mapping[str, Any], start_ns: int
    ) -> None:
        name = sensor.name
        if sensor.producer != "gnss":
            raise ConfigError(
                f"topology.sensors.{name}.producer: the nmea driver gives GNSS fixes; "
                f"expected producer: gnss, got {sensor.producer}"
            )
        address = options.get("device")
        if not isinstance(address, str) or not address:
            raise ConfigError(
                f"sensors.{name}.driver.options.device: expected a serial device path, "
                f"tcp://HOST:PORT or a file, got {address!r}"
            )
        self.sensor = sensor
        on_error = getattr(node, "set_error", None)  # the node's status shows what is wrong
        self.faults = Faults(f"nmea {address}", on_error)
        self.parser = NmeaParser(
            self.faults,
            uere_m=option(options, "uere_m", 4.0, name, float),
            gst_wait_s=option(options, "gst_wait_s", 0.5, name, float),
            require_checksum=option(options, "require_checksum", True, name, bool),
        )
        self.gnss = GnssFixes.for_sensor(sensor)
        self.out = StreamPublisher(node, sensor)
        self._replay: list[Fix] | None = None
        self._i = 0
        link = open_link(address, baud=option(options, "baud", 9600, name, int), driver="nmea")
        path = address[len("file://") :] if address.startswith("file://") else address
        if _is_regular_file(path):
            rate = option(options, "rate", 1.0, name, float)
            if not rate > 0:
                raise ConfigError(f"sensors.{name}.driver.options.rate: expected > 0, got {rate}")
            self._replay = self._paced(path, start_ns, rate)
            self.link: Reconnecting | None = None
        else:
            reconnect_s = option(options, "reconnect_s", 1.0, name, float)
            self.link = Reconnecting(link, f"nmea {address}", reconnect_s, on_error)

    def _paced(self, path: str, start_ns: int, rate: float) -> list[Fix]:
        data = Path(path).read_bytes()
        fixes = self.parser.feed(data + b"\n", 0)
        fixes += self.parser.flush(2**62)
        if not fixes:
            raise ConfigError(
                f"sensors.{self.sensor.name}.driver.options.device: {path} holds no GNSS fix "
                f"({self.faults.total} malformed lines, {self.parser.no_fix} without a fix)"
            )
        t0 = fixes[0].time_of_day_s
        out = []
        for f in fixes:
            dt_s = (f.time_of_day_s - t0) % 86400.0  # across midnight UTC
            stamp = start_ns + round(dt_s * 1e9 / rate)
            out.append(Fix(stamp, f.lat_deg, f.lon_deg, f.alt_m, f.cov_enu_m2, f.time_of_day_s))
        out.sort(key=lambda f: f.stamp_ns)
        return out

    def poll(self, now_ns: int) -> int:
        if self._replay is not None:
            n = 0
            while self._i < len(self._replay) and self._replay[self._i].stamp_ns <= now_ns:
                n += self._publish(self._replay[self._i])
                self._i += 1
            return n
        assert self.link is not None
        data = self.link.read()
        fixes = self.parser.feed(data, now_ns) if data else self.parser.flush(now_ns)
        return sum(self._publish(f) for f in fixes)

    @property
    def done(self) -> bool:
        return self._replay is not None and self._i >= len(self._replay)

    def close(self) -> None:
        """Close the device."""
        if self.link is not None:
            self.link.close()

    def _publish(self, fix: Fix) -> int:
        kind = self.gnss.kind
        cov = fix.cov_enu_m2
        if cov is None:
            full = self.out.covariance(kind)
            cov = np.eye(3)
            cov[:2, :2] = full[:2, :2]
            if full.shape[0] == 6:
                cov[2, 2] = full[2, 2]
        alt = fix.alt_m
        if not np.isfinite(alt):  # RMC: no height; the datum's keeps the fix on its plane
            alt = self.gnss.datum.alt_m if self.gnss.datum is not None else 0.0
        try:
            values, c, mask = self.gnss.position(fix.lat_deg, fix.lon_deg, alt, cov)
            self.out.publish(kind, fix.stamp_ns, values, c, mask)
        except MessageError as err:
            self.faults("fix values", str(err))
            return 0
        return 1


def _is_regular_file(path: str) -> bool:
    try:
        return stat.S_ISREG(Path(path).stat().st_mode)
    except OSError:
        return False


def make_nmea_driver(
    node: Any, _config: VindConfig, sensor: Sensor, options: Mapping[str, Any], start_ns: int
) -> NmeaDriver:
    """The ``nmea`` driver of a sensor."""
    return NmeaDriver(node, sensor, options, start_ns)
