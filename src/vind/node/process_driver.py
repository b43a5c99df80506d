"""The ``process`` driver: a sensor program of the user's, in any language, started by the
node; it writes one JSON object per line on its standard output, and each becomes a message.

The protocol (``docs/drivers.md`` has examples)::

    {"values": [1.0, 2.0, null]}
    {"stream": "gyro", "values": [null, null, null, 0.01, 0.0, 0.3],
     "stamp_ns": 1767000000000000000}

* ``values`` (required): the message's values in the kind's order (``vind.msg`` documents
  them: Pose2D x, y, yaw; Pose3D x, y, z, qw, qx, qy, qz; ...); ``null`` = not measured (its
  mask bit is cleared).
* ``stream``: which of the sensor's streams (``gyro`` / ``accel`` of an ``imu`` sensor, or a
  message kind such as ``Twist3D``); may be left out by a sensor with one stream.
* ``stamp_ns``: the time of validity, integer nanoseconds since the Unix epoch; default: when
  the line arrived.
* ``covariance``: the full covariance (dim × dim, nested or flat); default: the sensor's
  configured noise.
* ``mask``: the components to use (an integer bitfield); default: the configured ones.

Anything the program writes on its standard error goes to the node's log. A line that is not
such an object is counted and logged once per kind, and the program keeps running. When the
program exits it is started again after ``restart_s`` (the filter sees the sensor missing
meanwhile); when the node stops, the program gets SIGTERM (then SIGKILL after 2 s).
"""

from __future__ import annotations

import json
import logging
import math
import os
import shlex
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from vind.config import Sensor, VindConfig
from vind.errors import ConfigError, MessageError
from vind.msg import MessageKind, kind_from_name
from vind.node.devices import Faults, StreamPublisher, option

__all__ = ["ProcessDriver", "make_process_driver"]

log = logging.getLogger(__name__)

_MAX_LINE = 1 << 20


def _command(value: Any, sensor: str) -> list[str]:
    where = f"sensors.{sensor}.driver.options.command"
    if isinstance(value, str) and value.strip():
        return shlex.split(value)
    if (
        isinstance(value, Sequence)
        and not isinstance(value, str)
        and value
        and all(isinstance(v, str) for v in value)
    ):
        return [sys.executable if v == "{python}" else v for v in value]
    raise ConfigError(
        f"{where}: expected a command line (a string or a list of strings), got {value!r}"
    )


class ProcessDriver:
    """Runs a sensor program and publishes the JSON lines it writes (options:
    :data:`~vind.node.drivers.PROCESS`)."""

    def __init__(
        self, node: Any, sensor: Sensor, options: Mapping[str, Any], base_dir: str
    ) -> None:
        name = sensor.name
        self.sensor = sensor
        self.command = _command(options.get("command"), name)
        cwd = options.get("cwd")
        self.cwd = str(Path(base_dir) / str(cwd)) if cwd is not None else base_dir
        self.restart_s = option(options, "restart_s", 1.0, name, float)
        env = options.get("env") or {}
        if not isinstance(env, Mapping):
            raise ConfigError(f"sensors.{name}.driver.options.env: expected a mapping, got {env!r}")
        self.env = {**os.environ, **{str(k): str(v) for k, v in env.items()}}
        self.out = StreamPublisher(node, sensor)
        self._on_error = getattr(node, "set_error", None)
        self.faults = Faults(f"process {name}", self._on_error)
        self._streams: dict[str, MessageKind] = {}
        for s in sensor.streams:
            kind = kind_from_name(s.message)
            self._streams[s.message] = kind
            self._streams[s.topic.rsplit("/", 1)[-1]] = kind
        self._single = next(iter(self._streams.values())) if len(sensor.streams) == 1 else None
        self._proc: subprocess.Popen[bytes] | None = None
        self._buffer = b""
        self._start_at = 0.0
        self.starts = 0

    def _start(self) -> None:
        # the program's stdout is read without blocking the node; its stderr goes to ours
        self._proc = subprocess.Popen(
            self.command, cwd=self.cwd, env=self.env, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=None,
        )  # fmt: skip
        assert self._proc.stdout is not None
        os.set_blocking(self._proc.stdout.fileno(), False)
        self._buffer = b""
        self.starts += 1
        log.info(
            "%s: started %s (pid %d)", self.sensor.name, shlex.join(self.command), self._proc.pid
        )

    def poll(self, now_ns: int) -> int:
        proc = self._proc
        if proc is None:
            if time.monotonic() < self._start_at:
                return 0
            try:
                self._start()
            except OSError as err:
                self._start_at = time.monotonic() + self.restart_s
                self.faults("cannot start", f"{shlex.join(self.command)}: {err}")
                return 0
            proc = self._proc
            assert proc is not None
        assert proc.stdout is not None
        before = self.out.published
        chunks: list[bytes] = []
        eof = False
        while True:
            try:
                data = proc.stdout.read(65536)
            except BlockingIOError:
                break
            if data is None:
                break
            if not data:
                eof = True
                break
            chunks.append(data)
        if chunks:
            self._buffer += b"".join(chunks)
            *lines, self._buffer = self._buffer.split(b"\n")
            if len(self._buffer) > _MAX_LINE:
                self.faults("line too long", f"{len(self._buffer)} bytes without a line end")
                self._buffer = b""
            for line in lines:
                self._line(line, now_ns)
        if eof:
            code = proc.wait()
            proc.stdout.close()
            self._proc = None
            self._start_at = time.monotonic() + self.restart_s
            if self._on_error is not None:
                self._on_error(f"{self.sensor.name}: the sensor program exited with code {code}")
            log.warning(
                "%s: the sensor program %s exited with code %s; starting it again in %.1f s",
                self.sensor.name, shlex.join(self.command), code, self.restart_s,
            )  # fmt: skip
        return self.out.published - before

    def _line(self, raw: bytes, now_ns: int) -> None:
        text = raw.strip()
        if not text:
            return
        try:
            obj = json.loads(text)
        except (UnicodeDecodeError, ValueError) as err:
            self.faults("not JSON", f"{text[:60]!r}: {err}")
            return
        if not isinstance(obj, dict):
            self.faults("not an object", f"{text[:60]!r}")
            return
        try:
            self._publish(obj, now_ns)
        except (MessageError, ValueError, TypeError) as err:
            self.faults("bad message", f"{text[:80]!r}: {err}")

    def _publish(self, obj: Mapping[str, Any], now_ns: int) -> None:
        stream = obj.get("stream")
        if stream is None:
            if self._single is None:
                raise ValueError(f'expected "stream" (one of {", ".join(sorted(self._streams))})')
            kind = self._single
        elif stream in self._streams:
            kind = self._streams[stream]
        else:
            raise ValueError(
                f"no stream {stream!r} on this sensor (it has {', '.join(sorted(self._streams))})"
            )
        raw = obj.get("values")
        if not isinstance(raw, list):
            raise ValueError(f'expected "values": a list of {kind.spec.value_size} numbers or null')
        values = [math.nan if v is None else float(v) for v in raw]
        stamp = obj.get("stamp_ns", now_ns)
        if isinstance(stamp, bool) or not isinstance(stamp, int):
            raise ValueError(f'expected "stamp_ns": integer nanoseconds, got {stamp!r}')
        cov = obj.get("covariance")
        c = None if cov is None else np.asarray(cov, dtype=np.float64)
        mask = obj.get("mask")
        if mask is not None and (isinstance(mask, bool) or not isinstance(mask, int)):
            raise ValueError(f'expected "mask": an integer bitfield, got {mask!r}')
        if c is not None and c.size == kind.spec.dim**2:
            c = c.reshape(kind.spec.dim, kind.spec.dim)
        self.out.publish(kind, stamp, values, c, mask)

    @property
    def done(self) -> bool:
        return False  # the program is started again when it exits

    def close(self) -> None:
        """Stop the program (SIGTERM, then SIGKILL after 2 s)."""
        proc = self._proc
        self._proc = None
        if proc is None:
            return
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(2.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()


def make_process_driver(
    node: Any, _config: VindConfig, sensor: Sensor, options: Mapping[str, Any], _start_ns: int
) -> ProcessDriver:
    """The ``process`` driver of a sensor; the program runs in ``cwd``, relative to the
    directory the node was started in (as the ``replay`` driver's ``file``)."""
    return ProcessDriver(node, sensor, options, str(Path.cwd()))
