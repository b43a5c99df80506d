"""Vind's Publisher/Subscriber against raw pyzmq + protobuf, between two processes, same run.

Side by side over tcp loopback, a sender (this process) and a receiver (a child process):

* **raw** (two frames): a pyzmq PUB socket (an XPUB, only to see the subscription arrive)
  sending two frames with ``send_multipart`` (topic, payload); the payload is a
  ``vind.v1.Pose3D`` filled field by field and serialized with ``SerializeToString``; the
  receiver's SUB reads them with ``recv_multipart`` and parses the payload with
  ``ParseFromString``, no validation.
* **raw1** (one frame, the fast way pyzmq offers): the same payload behind a topic prefix in one
  frame (``send(topic + b"\0" + payload)``); the receiver's plain ``recv()`` and
  ``ParseFromString`` of the bytes after the prefix. Vind also sends one frame; the targets
  hold against this baseline.
* **vind**: :class:`~vind.transport.Publisher` publishing a :class:`~vind.msg.SensorMessage`
  (Pose3D) and :class:`~vind.transport.Subscriber` receiving the validated ``SensorMessage``
  (``recv``; ``vind-batch``: ``recv_batch``): Vind's one-frame wire format, sequence and
  identity checks, ``vind.msg`` decoding.

Each runs plain and with CURVE (raw: curve keys set by hand on both sockets; Vind: secure mode,
keys from a temporary keys folder, the subscriber pinning the publisher's key). Figures:

* **throughput** [messages/s], measured at the receiver: the sender floods ``flood`` messages
  (high-water marks above that, so nothing is dropped), the receiver times from the first to
  the last message it has decoded.
* **one-way latency** p50/p99 [µs]: ``paced`` messages at 1 kHz, each stamped with
  ``time.monotonic_ns()`` (CLOCK_MONOTONIC, one clock for every process of the host) just
  before it is encoded; the receiver subtracts the stamp from its own clock once the message is
  decoded.
* **ratios**: Vind/raw throughput (target ≥ 0.8) and Vind's added p50 latency (target
  ≤ 50 µs), plain and CURVE, against both raw baselines (the targets: against ``raw1``).
* **per-message costs in one process** (best of several loops): raw parse, ``vind.msg.decode``
  (parse + validation + numpy view; with the benchmark's fixed covariance, and with one that
  changes every message), the receive-path checks, encode on both sides (Vind: the
  ``SensorEncoder`` a publisher uses); they say where Vind's time goes.

The machine is shared: raw and Vind trials alternate (both see the same moment's load), every
figure is the best of ``repeats`` trials (highest throughput, lowest percentiles), and the
ratios are given both from the bests and as the median of the trial-by-trial ratios.
Run: ``.venv/bin/python benchmarks/bench_transport.py`` (or ``python -m benchmarks transport``).
"""

from __future__ import annotations

import argparse
import json
import queue
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import zmq

from vind.msg import (
    MessageBatch,
    MessageKind,
    SensorEncoder,
    SensorMessage,
    decode,
    decode_rows,
    encode,
    sensor_message,
)
from vind.transport import (
    CurveContext,
    Publisher,
    SecurityOptions,
    Subscriber,
    TransportOptions,
    generate_keys,
)
from vind.v1 import sensor_pb2

TOPIC = "pose3d"
PUB_NAME, SUB_NAME = "bench-pub", "bench-sub"
RATE_HZ = 1000.0
HWM = 1_000_000
#: raw pyzmq (two frames, one frame); Vind with Subscriber.recv (one message per call); Vind
#: with recv_batch
MODES = ("raw", "raw1", "vind", "vind-batch")
RAWS = ("raw", "raw1")
#: the one-frame raw message: the topic, a separator, the payload
PREFIX = TOPIC.encode() + b"\0"

# one Pose3D: position, unit quaternion, a symmetric 6x6 covariance
_POSITION = (1.0, 2.0, 3.0)
_Q_WXYZ = (0.9238795325112867, 0.0, 0.0, 0.3826834323650898)
_COV = (np.eye(6) * 0.01 + 0.001).reshape(-1).tolist()


def _base_message() -> SensorMessage:
    return sensor_message(
        MessageKind.POSE3D,
        1,
        [*_POSITION, *_Q_WXYZ],
        np.array(_COV).reshape(6, 6),
        frame_id="map",
        source_id="bench",
    )


def _message_maker() -> Callable[[int], SensorMessage]:
    """A new SensorMessage per stamp, as cheap as it gets: the constructor on arrays validated
    once (``sensor_message`` would validate them again each time; ``dataclasses.replace`` costs
    more than the constructor)."""
    b = _base_message()
    kind, values, cov, mask = b.kind, b.values, b.covariance, b.mask

    def make(stamp_ns: int) -> SensorMessage:
        return SensorMessage(kind, stamp_ns, values, cov, mask, "map", "bench", 0, b.clock)

    return make


def _raw_payload(stamp_ns: int, seq: int) -> bytes:
    """What a raw pyzmq user sends: a Pose3D filled from its values and serialized."""
    pb = sensor_pb2.Pose3D()
    h = pb.header
    h.stamp_ns = stamp_ns
    h.frame_id = "map"
    h.source_id = "bench"
    h.seq = seq
    p, q = pb.position, pb.orientation
    p.x, p.y, p.z = _POSITION
    q.w, q.x, q.y, q.z = _Q_WXYZ
    pb.covariance.extend(_COV)
    return pb.SerializeToString()


# --- the receiver (child process) -------------------------------------------------------------


def _emit(**fields: Any) -> None:
    print(json.dumps(fields), flush=True)


def _receiver(ns: argparse.Namespace) -> int:
    ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
    timeout_ms = 120_000  # the other pair's trials run meanwhile
    if ns.mode in RAWS:
        sock = ctx.socket(zmq.SUB)
        sock.setsockopt(zmq.RCVHWM, HWM)
        sock.setsockopt(zmq.LINGER, 0)
        sock.setsockopt(zmq.RCVTIMEO, timeout_ms)
        if ns.keys_dir:
            pub_key = Path(ns.keys_dir, "raw-server.key").read_bytes()
            public, secret = zmq.curve_keypair()
            sock.setsockopt(zmq.CURVE_SERVERKEY, pub_key)
            sock.setsockopt(zmq.CURVE_PUBLICKEY, public)
            sock.setsockopt(zmq.CURVE_SECRETKEY, secret)
        sock.setsockopt(zmq.SUBSCRIBE, TOPIC.encode())
        sock.connect(ns.endpoint)
        Pose3D = sensor_pb2.Pose3D
        if ns.mode == "raw":
            recv = sock.recv_multipart

            def receive() -> int:
                frames = recv()
                pb = Pose3D()
                pb.ParseFromString(frames[1])
                return pb.header.stamp_ns

        else:
            recv1 = sock.recv
            n = len(PREFIX)

            def receive() -> int:
                pb = Pose3D()
                pb.ParseFromString(recv1()[n:])
                return pb.header.stamp_ns

        close: Callable[[], None] = sock.close
    else:
        curve = None
        if ns.keys_dir:
            sec = SecurityOptions(enabled=True, keys_dir=Path(ns.keys_dir))
            curve = CurveContext(sec, SUB_NAME, ctx)
        sub = Subscriber(
            ctx,
            TOPIC,
            MessageKind.POSE3D,
            options=TransportOptions(hwm=HWM),
            security=curve,
        )
        sub.connect(ns.endpoint, publisher=PUB_NAME)
        sub_recv = sub.recv

        def receive() -> int:
            m = sub_recv(timeout_ms / 1000)
            assert isinstance(m, SensorMessage)
            return m.stamp_ns

        if ns.mode == "vind-batch":
            # Subscriber.recv_batch: what is queued, validated together, as a MessageBatch;
            # its stamps are handed out one by one so the loops below stay the same
            recv_batch = sub.recv_batch
            pending: list[int] = []

            def receive() -> int:
                if not pending:
                    pending.extend(reversed(recv_batch(256, timeout_ms / 1000).stamps_ns.tolist()))
                return pending.pop()

        def close() -> None:
            _emit(event="stats", lost=sub.stats.lost, rejected=sub.stats.rejected)
            sub.close()
            if curve is not None:
                curve.close()

    mono = time.monotonic_ns
    try:
        for trial in range(ns.repeats):
            _emit(event="ready", phase="flood", trial=trial)
            receive()
            t_first = mono()
            for _ in range(ns.flood - 1):
                receive()
            t_last = mono()
            _emit(event="flood", trial=trial, received=ns.flood, span_s=(t_last - t_first) / 1e9)
        for trial in range(ns.repeats):
            _emit(event="ready", phase="paced", trial=trial)
            lat = []
            for _ in range(ns.paced):
                stamp = receive()
                lat.append(mono() - stamp)
            lat_us = np.array(lat, dtype=np.float64) / 1e3
            _emit(
                event="paced",
                trial=trial,
                p50_us=float(np.percentile(lat_us, 50)),
                p99_us=float(np.percentile(lat_us, 99)),
                max_us=float(lat_us.max()),
            )
    except zmq.Again:
        _emit(event="error", error="receive timed out")
        return 1
    finally:
        close()
        ctx.destroy(linger=0)
    return 0


# --- the sender (this process) ----------------------------------------------------------------


class _Child:
    """The receiver process; its JSON lines are read by a thread (no select on a buffered
    pipe: a line already buffered would not wake it)."""

    def __init__(self, args: list[str]) -> None:
        self.popen = subprocess.Popen(
            [sys.executable, str(Path(__file__).resolve()), *args],
            stdout=subprocess.PIPE,
            text=True,
        )
        self._lines: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for text in self.popen.stdout:
            self._lines.put(json.loads(text))
        self._lines.put(None)

    def line(self, event: str, timeout_s: float = 60.0) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                doc = self._lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                raise TimeoutError(f"receiver: no {event!r} line within {timeout_s} s") from None
            if doc is None:
                raise RuntimeError(f"receiver exited ({self.popen.wait()}) before {event!r}")
            if doc["event"] == "error":
                raise RuntimeError(f"receiver: {doc['error']}")
            if doc["event"] == event:
                return doc

    def close(self) -> None:
        try:
            self.popen.wait(10)
        except subprocess.TimeoutExpired:
            self.popen.kill()
            self.popen.wait()
        self._reader.join(5)


def _pace(send: Callable[[int], None], count: int, rate_hz: float) -> None:
    """Call ``send(stamp_ns)`` ``count`` times at ``rate_hz`` (sleep, then spin the last 0.2 ms)."""
    period_ns = round(1e9 / rate_hz)
    mono = time.monotonic_ns
    t = mono()
    for _ in range(count):
        t += period_ns
        while True:
            left = t - mono()
            if left <= 0:
                break
            if left > 300_000:
                time.sleep((left - 200_000) / 1e9)
        send(mono())


class _Pair:
    """One sender (raw or vind, plain or CURVE) in this process and its receiver process."""

    def __init__(self, mode: str, secure: bool, flood: int, paced: int, repeats: int) -> None:
        self.mode, self.flood, self.paced = mode, flood, paced
        self.ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
        self._tmp = tempfile.TemporaryDirectory(prefix="vind-bench-")
        keys = Path(self._tmp.name)
        self._curve: CurveContext | None = None
        self._pub: Publisher | None = None
        self._raw: zmq.Socket[bytes] | None = None
        self._child: _Child | None = None
        self.rates: list[float] = []
        self.send_rates: list[float] = []
        self.p50s: list[float] = []
        self.p99s: list[float] = []
        try:
            if mode in RAWS:
                raw = self._raw = self.ctx.socket(zmq.XPUB)
                raw.setsockopt(zmq.SNDHWM, HWM)
                raw.setsockopt(zmq.LINGER, 0)
                if secure:
                    public, secret = zmq.curve_keypair()
                    (keys / "raw-server.key").write_bytes(public)
                    raw.setsockopt(zmq.CURVE_SERVER, 1)
                    raw.setsockopt(zmq.CURVE_PUBLICKEY, public)
                    raw.setsockopt(zmq.CURVE_SECRETKEY, secret)
                raw.bind("tcp://127.0.0.1:*")
                endpoint = raw.getsockopt_string(zmq.LAST_ENDPOINT)
                send_multipart = raw.send_multipart
                send1 = raw.send
                topic = TOPIC.encode()
                seq = [0]

                def send(stamp_ns: int) -> None:
                    send_multipart((topic, _raw_payload(stamp_ns, seq[0])))
                    seq[0] += 1

                if mode == "raw1":

                    def send(stamp_ns: int) -> None:
                        send1(PREFIX + _raw_payload(stamp_ns, seq[0]))
                        seq[0] += 1

            else:
                if secure:
                    for name in (PUB_NAME, SUB_NAME):
                        generate_keys(keys, name)
                    self._curve = CurveContext(
                        SecurityOptions(enabled=True, keys_dir=keys), PUB_NAME, self.ctx
                    )
                pub = self._pub = Publisher(
                    self.ctx,
                    TOPIC,
                    MessageKind.POSE3D,
                    node=PUB_NAME,
                    instance=1,
                    options=TransportOptions(hwm=HWM),
                    security=self._curve,
                )
                endpoint = pub.endpoint
                publish = pub.publish
                make = _message_maker()

                def send(stamp_ns: int) -> None:
                    publish(make(stamp_ns))

            self.send = send
            args = ["--serve", mode, "--endpoint", endpoint, "--flood", str(flood)]
            args += ["--paced", str(paced), "--repeats", str(repeats)]
            if secure:
                args += ["--keys-dir", str(keys)]
            self._child = _Child(args)
        except BaseException:
            self.close()
            raise

    def wait_subscribed(self) -> None:
        if self._raw is not None:
            if not self._raw.poll(20_000):
                raise TimeoutError("raw: no subscription within 20 s")
            self._raw.recv()
        elif self._pub is not None:
            self._pub.wait_for_subscribers(1, 20.0)

    def flood_trial(self) -> None:
        assert self._child is not None
        self._child.line("ready")
        mono, send = time.monotonic_ns, self.send
        t0 = mono()
        for _ in range(self.flood):
            send(t0)
        self.send_rates.append(self.flood / ((mono() - t0) / 1e9))
        done = self._child.line("flood")
        self.rates.append((done["received"] - 1) / done["span_s"])

    def paced_trial(self) -> None:
        assert self._child is not None
        self._child.line("ready")
        _pace(self.send, self.paced, RATE_HZ)
        done = self._child.line("paced")
        self.p50s.append(done["p50_us"])
        self.p99s.append(done["p99_us"])

    def figures(self) -> dict[str, float]:
        if self.mode not in RAWS and self._child is not None:
            stats = self._child.line("stats")
            if stats["lost"] or stats["rejected"]:
                raise RuntimeError(f"vind receiver lost or rejected messages: {stats}")
        return {
            "throughput_msg_s": max(self.rates),
            "throughput_median_msg_s": statistics.median(self.rates),
            "send_rate_msg_s": max(self.send_rates),
            "latency_p50_us": min(self.p50s),
            "latency_p99_us": min(self.p99s),
        }

    def close(self) -> None:
        if self._child is not None:
            self._child.close()
            self._child = None
        if self._pub is not None:
            self._pub.close()
        if self._raw is not None:
            self._raw.close(0)
        if self._curve is not None:
            self._curve.close()
        self.ctx.destroy(linger=0)
        self._tmp.cleanup()


def _run_pairs(secure: bool, flood: int, paced: int, repeats: int) -> dict[str, dict[str, float]]:
    """Raw and Vind side by side: their trials alternate, so both see the same machine load."""
    pairs: dict[str, _Pair] = {}
    try:
        for mode in MODES:
            pairs[mode] = _Pair(mode, secure, flood, paced, repeats)
        for pair in pairs.values():
            pair.wait_subscribed()
        for _ in range(repeats):
            for pair in pairs.values():
                pair.flood_trial()
        for _ in range(repeats):
            for pair in pairs.values():
                pair.paced_trial()
        out = {mode: pair.figures() for mode, pair in pairs.items()}
        # trial by trial (the same moment's load on both), then the median
        for base in RAWS:
            raw = pairs[base]
            for mode in MODES[2:]:
                vind = pairs[mode]
                out[f"paired_{mode}_{base}"] = {
                    "throughput_ratio": statistics.median(
                        v / r for v, r in zip(vind.rates, raw.rates, strict=True)
                    ),
                    "added_p50_us": statistics.median(
                        v - r for v, r in zip(vind.p50s, raw.p50s, strict=True)
                    ),
                }
        return out
    finally:
        for pair in pairs.values():
            pair.close()


# --- per-message costs in one process ---------------------------------------------------------


def _best_us(fn: Callable[[], object], loops: int, repeats: int = 7) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(loops):
            fn()
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / loops


def _best_batch_us(
    fill: Callable[[int], None], drain: Callable[[int], None], n: int, repeats: int = 7
) -> tuple[float, float]:
    """Per-message send and receive times (best of ``repeats``) of ``n`` messages queued by
    ``fill`` and read back by ``drain`` in one process (inproc: no network, no other process)."""
    send = recv = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fill(n)
        t1 = time.perf_counter()
        drain(n)
        t2 = time.perf_counter()
        send, recv = min(send, t1 - t0), min(recv, t2 - t1)
    return 1e6 * send / n, 1e6 * recv / n


def _costs(loops: int = 10_000) -> dict[str, float]:
    """Per-message costs in one process: encode/decode alone, then send and receive through
    inproc sockets (raw two frames, Vind's four with its checks, generic and typed)."""
    base = _base_message()
    payload = encode(base)
    Pose3D = sensor_pb2.Pose3D
    make = _message_maker()

    def parse() -> object:
        pb = Pose3D()
        pb.ParseFromString(payload)
        return pb

    encoder = SensorEncoder(MessageKind.POSE3D)  # what a Publisher encodes with

    def vind_encode() -> object:
        return encoder.encode(make(5), 1)

    # a covariance that changes with every message: decode cannot reuse the last one's check
    other = encode(sensor_message(MessageKind.POSE3D, 1, [*_POSITION, *_Q_WXYZ], np.eye(6) * 0.02))
    alternate = [payload, other]

    def decode_changing_covariance() -> object:
        alternate.reverse()
        return decode(MessageKind.POSE3D, alternate[0])

    payloads = [payload] * 256

    def decode_256() -> object:
        return decode_rows(MessageKind.POSE3D, payloads)

    out = {
        "cost_raw_encode_us": _best_us(lambda: _raw_payload(5, 1), loops),
        "cost_vind_encode_us": _best_us(vind_encode, loops),
        "cost_raw_parse_us": _best_us(parse, loops),
        "cost_vind_decode_us": _best_us(lambda: decode(MessageKind.POSE3D, payload), loops),
        "cost_vind_decode_changing_covariance_us": _best_us(decode_changing_covariance, loops),
        "cost_vind_decode_rows_us": _best_us(decode_256, loops // 256 + 1) / 256,
    }
    ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
    inproc = TransportOptions(kind="inproc", hwm=HWM)
    try:
        xpub = ctx.socket(zmq.XPUB)
        xpub.setsockopt(zmq.SNDHWM, HWM)
        xpub.bind("inproc://bench-raw")
        sub = ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.RCVHWM, HWM)
        sub.setsockopt(zmq.SUBSCRIBE, TOPIC.encode())
        sub.connect("inproc://bench-raw")
        xpub.recv()
        topic = TOPIC.encode()

        def raw_fill(n: int) -> None:
            for i in range(n):
                xpub.send_multipart((topic, _raw_payload(5, i)))

        def raw_drain(n: int) -> None:
            for _ in range(n):
                frames = sub.recv_multipart()
                pb = Pose3D()
                pb.ParseFromString(frames[1])

        send_us, recv_us = _best_batch_us(raw_fill, raw_drain, loops)
        out["cost_raw_send_us"], out["cost_raw_recv_us"] = send_us, recv_us
        n_prefix = len(PREFIX)

        def raw1_fill(n: int) -> None:
            for i in range(n):
                xpub.send(PREFIX + _raw_payload(5, i))

        def raw1_drain(n: int) -> None:
            for _ in range(n):
                pb = Pose3D()
                pb.ParseFromString(sub.recv()[n_prefix:])

        send_us, recv_us = _best_batch_us(raw1_fill, raw1_drain, loops)
        out["cost_raw1_send_us"], out["cost_raw1_recv_us"] = send_us, recv_us
        for label, kind in (("generic", None), ("typed", MessageKind.POSE3D)):
            pub = Publisher(ctx, TOPIC, MessageKind.POSE3D, node=PUB_NAME, instance=1,
                            options=inproc)  # fmt: skip
            vsub = Subscriber(ctx, TOPIC, kind, options=inproc)
            vsub.connect(pub.endpoint, publisher=PUB_NAME)
            pub.wait_for_subscribers(1, 5.0)

            def vind_fill(n: int, publish: Callable[[SensorMessage], int] = pub.publish) -> None:
                for i in range(n):
                    publish(make(i))

            def vind_drain(n: int, recv: Callable[[float], object] = vsub.recv) -> None:
                for _ in range(n):
                    recv(5.0)

            send_us, recv_us = _best_batch_us(vind_fill, vind_drain, loops)
            out["cost_vind_publish_us"] = send_us
            out[f"cost_vind_recv_{label}_us"] = recv_us
            if kind is not None:

                def vind_drain_batch(
                    n: int, recv_batch: Callable[[int, float], MessageBatch] = vsub.recv_batch
                ) -> None:
                    got = 0
                    while got < n:
                        got += len(recv_batch(256, 5.0))

                out["cost_vind_recv_batch_us"] = _best_batch_us(vind_fill, vind_drain_batch, loops)[
                    1
                ]
            vsub.close()
            pub.close()
        xpub.close(0)
        sub.close(0)
    finally:
        ctx.destroy(linger=0)
    out["vind_decode_share_of_receive"] = (
        out["cost_vind_decode_us"] / out["cost_vind_recv_typed_us"]
    )
    return out


# --- figures ----------------------------------------------------------------------------------


def run(flood: int = 30_000, paced: int = 2_000, repeats: int = 5) -> dict[str, float]:
    """Runs the eight pairs (raw / raw1 / vind recv / vind recv_batch, plain / CURVE) and the
    in-process costs.

    Args:
        flood: messages per throughput trial.
        paced: messages per latency trial (at 1 kHz).
        repeats: trials per pair (best taken: the machine is shared and noisy).

    Returns:
        Figures per pair (``plain_raw1_throughput_msg_s``, ``curve_vind_batch_latency_p99_us``...),
        the ratios of the bests ``<label>_<vind|vind_batch>_throughput_ratio_over_<raw|raw1>``
        and ``..._added_p50_latency_us_over_<raw|raw1>``, the medians of the trial-by-trial
        ratios (``..._paired_median_...``), and the per-message costs.
    """
    figures: dict[str, float] = {"flood": flood, "paced": paced, "repeats": repeats}
    for label, secure in (("plain", False), ("curve", True)):
        pair = _run_pairs(secure, flood, paced, repeats)
        for mode in MODES:
            for key, value in pair[mode].items():
                figures[f"{label}_{mode.replace('-', '_')}_{key}"] = value
        for base in RAWS:
            for mode in MODES[2:]:
                m = mode.replace("-", "_")
                paired = pair[f"paired_{mode}_{base}"]
                figures[f"{label}_{m}_paired_median_throughput_ratio_over_{base}"] = paired[
                    "throughput_ratio"
                ]
                figures[f"{label}_{m}_paired_median_added_p50_us_over_{base}"] = paired[
                    "added_p50_us"
                ]
                figures[f"{label}_{m}_throughput_ratio_over_{base}"] = (
                    pair[mode]["throughput_msg_s"] / pair[base]["throughput_msg_s"]
                )
                figures[f"{label}_{m}_added_p50_latency_us_over_{base}"] = (
                    pair[mode]["latency_p50_us"] - pair[base]["latency_p50_us"]
                )
    figures.update(_costs())
    return figures


def main() -> int:
    """Prints the figures of :func:`run` and whether the targets are met."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--serve", choices=MODES, help=argparse.SUPPRESS)
    parser.add_argument("--endpoint", help=argparse.SUPPRESS)
    parser.add_argument("--keys-dir", help=argparse.SUPPRESS)
    parser.add_argument("--flood", type=int, default=30_000, help="messages per throughput trial")
    parser.add_argument("--paced", type=int, default=2_000, help="messages per latency trial")
    parser.add_argument("--repeats", type=int, default=5, help="trials (best taken)")
    ns = parser.parse_args()
    if ns.serve:
        ns.mode = ns.serve
        return _receiver(ns)
    figures = run(ns.flood, ns.paced, ns.repeats)
    for key, value in figures.items():
        print(f"{key:48s} {value:14.6g}")
    for label in ("plain", "curve"):
        for mode, api in (("vind", "recv"), ("vind_batch", "recv_batch")):
            for base in RAWS:
                ratio = figures[f"{label}_{mode}_throughput_ratio_over_{base}"]
                added = figures[f"{label}_{mode}_added_p50_latency_us_over_{base}"]
                pr = figures[f"{label}_{mode}_paired_median_throughput_ratio_over_{base}"]
                pa = figures[f"{label}_{mode}_paired_median_added_p50_us_over_{base}"]
                target = " (targets ≥ 0.8, ≤ 50 µs)" if base == "raw1" else ""
                print(
                    f"{label}, {api} vs {base}: throughput {ratio:.2f} (paired median "
                    f"{pr:.2f}), added p50 {added:.1f} µs (paired median {pa:.1f}){target}"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
