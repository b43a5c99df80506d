"""vind viz against a live vind run: a WebSocket client that speaks the Foxglove protocol
itself sees the channels advertised, subscribes, and decodes live messages with the schemas
the server advertised (protobuf FileDescriptorSets), the Vind estimates and the views."""

from __future__ import annotations

import asyncio
import base64
import json
import math
import socket
import struct
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from tests.integration._live import ROOT, live_run

websockets = pytest.importorskip("websockets", reason="needs websockets (the dev extra)")
pytest.importorskip("foxglove", reason="needs foxglove-sdk (the viz extra)")

pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("vind-run")]


def _message_class(schema_b64: str, name: str) -> Any:
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


async def _client(url: str, want: dict[str, int]) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """Connect, collect advertisements until every wanted topic is there, subscribe to them,
    and decode ``want[topic]`` messages of each with its advertised schema."""
    from websockets.asyncio.client import connect
    from websockets.typing import Subprotocol

    channels: dict[str, Any] = {}
    got: dict[str, list[Any]] = {t: [] for t in want}
    async with connect(url, subprotocols=[Subprotocol("foxglove.sdk.v1")], open_timeout=10) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        first = json.loads(await asyncio.wait_for(ws.recv(), 10))
        assert first["op"] == "serverInfo"
        subscribed: dict[int, str] = {}
        channel_ids: set[int] = set()
        decoders: dict[str, Any] = {}
        subscribed_at: dict[int, float] = {}  # channel id -> when subscribed
        channel_of: dict[int, int] = {}  # subscription id -> channel id
        resubscribed = 0
        deadline = time.monotonic() + 60
        while any(len(got[t]) < n for t, n in want.items()):
            # a subscription that has brought nothing for 10 s while the others flow is made
            # again, as a viewer does when a panel stays empty: on the loaded 2-core CI
            # machine foxglove-sdk's server was seen (twice in six full runs) to leave one
            # channel of a client silent for a whole minute while it served the rest
            now = time.monotonic()
            for sub_id, topic in list(subscribed.items()):
                ch_id = channel_of[sub_id]
                if not got[topic] and now - subscribed_at[ch_id] > 10.0 and resubscribed < 8:
                    resubscribed += 1
                    new_id = max(subscribed) + 1
                    await ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [sub_id]}))
                    del subscribed[sub_id]
                    subscribed[new_id] = topic
                    channel_of[new_id] = ch_id
                    subscribed_at[ch_id] = now
                    await ws.send(
                        json.dumps(
                            {
                                "op": "subscribe",
                                "subscriptions": [{"id": new_id, "channelId": ch_id}],
                            }
                        )
                    )
            left = deadline - time.monotonic()
            assert left > 0, (
                f"not all in time: { {t: len(v) for t, v in got.items()} }; "
                f"advertised: {sorted(channels)}"
            )
            try:
                frame = await asyncio.wait_for(ws.recv(), min(left, 5.0))
            except TimeoutError:
                continue
            if isinstance(frame, str):
                msg = json.loads(frame)
                if msg["op"] != "advertise":
                    continue
                subs = []
                for ch in msg["channels"]:
                    channels[ch["topic"]] = ch
                    # by channel id: the protocol lets a server advertise a topic again under
                    # a new channel id, which a client must subscribe to as well
                    if ch["topic"] in want and ch["id"] not in channel_ids:
                        channel_ids.add(ch["id"])
                        if ch["encoding"] == "protobuf":
                            assert ch["schemaEncoding"] == "protobuf"
                            decoders[ch["topic"]] = _message_class(ch["schema"], ch["schemaName"])
                        else:
                            assert ch["encoding"] == "json"
                            decoders[ch["topic"]] = json.loads
                        sub_id = max(subscribed, default=0) + 1
                        subscribed[sub_id] = ch["topic"]
                        channel_of[sub_id] = ch["id"]
                        subscribed_at[ch["id"]] = time.monotonic()
                        subs.append({"id": sub_id, "channelId": ch["id"]})
                if subs:
                    await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
                continue
            assert frame[0] == 0x01  # message data
            sub_id, log_ns = struct.unpack_from("<IQ", frame, 1)
            if sub_id not in subscribed:
                continue  # in flight before its unsubscribe
            topic = subscribed[sub_id]
            payload = bytes(frame[13:])
            dec = decoders[topic]
            value = dec(payload) if dec is json.loads else dec.FromString(payload)
            assert abs(log_ns - time.time_ns()) < 60e9
            if len(got[topic]) < want[topic]:
                got[topic].append(value)
    return channels, got


def test_a_foxglove_client_decodes_live_estimates_and_views(tmp_path: Path) -> None:
    with live_run(tmp_path, wait_topics=("ekf", "hexamite")) as endpoint:
        proc = subprocess.Popen(
            [sys.executable, "-m", "vind", "viz", "--port", "0", "--directory", endpoint],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert proc.stdout is not None
            line = proc.stdout.readline()
            assert line.startswith("vind viz: serving ws://127.0.0.1:"), (
                line,
                proc.stderr.read() if proc.poll() is not None else "",  # type: ignore[union-attr]
            )
            url = line.split()[3]
            want = {
                "ekf": 20,
                "hexamite": 3,
                "/tf": 3,
                "/viz/ekf/pose": 3,
                "/viz/ekf/path": 2,
                "/viz/estimates": 2,
                "/viz/sensors": 2,
                "/viz/ekf/nis": 1,
            }
            channels, got = asyncio.run(_client(url, want))
        finally:
            proc.terminate()
            _out, err = proc.communicate(timeout=30)
        assert "Traceback" not in err, err
        # a port held by another program: one line naming it, exit code 1
        with socket.socket() as held:
            held.bind(("127.0.0.1", 0))
            held.listen()
            port = held.getsockname()[1]
            r = subprocess.run(
                [sys.executable, "-m", "vind", "viz", "--port", str(port), "--directory", endpoint],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=60,
                check=False,
            )
        assert r.returncode == 1, r.stderr
        last = r.stderr.strip().splitlines()[-1]
        assert last.startswith(f"vind: error: --port {port}: cannot serve on 127.0.0.1:{port}")
    # the Vind topics keep their own types and schemas
    assert channels["ekf"]["schemaName"] == "vind.v1.Estimate"
    assert channels["hexamite"]["schemaName"] == "vind.v1.Pose2D"
    est = got["ekf"][-1]
    assert est.filter == "ekf" and len(est.state) == len(est.state_names) > 0
    assert all(math.isfinite(v) for v in est.state)
    stamps = [e.header.stamp_ns for e in got["ekf"]]
    assert stamps == sorted(stamps) and stamps[-1] > stamps[0]  # live, advancing
    # the views, decoded with the foxglove schemas the server advertised
    assert channels["/viz/ekf/pose"]["schemaName"] == "foxglove.PoseInFrame"
    by_stamp = {e.header.stamp_ns: e for e in got["ekf"]}
    pairs = [
        (p, by_stamp[ns])
        for p in got["/viz/ekf/pose"]
        if (ns := p.timestamp.seconds * 10**9 + p.timestamp.nanos) in by_stamp
    ]
    assert pairs, "no pose view at the stamp of an estimate received"
    for p, e in pairs:  # the view is the estimate's pose
        assert p.pose.position.x == e.pose.position.x and p.pose.position.y == e.pose.position.y
        assert p.frame_id == e.header.frame_id
    tf = got["/tf"][-1].transforms[0]
    assert tf.parent_frame_id and tf.child_frame_id
    assert len(got["/viz/ekf/path"][-1].poses) >= 2
    ellipsoid = got["/viz/estimates"][-1].entities[0]
    assert ellipsoid.id == "ekf" and ellipsoid.spheres[0].size.x > 0
    sensors = got["/viz/sensors"][-1].entities[0]
    assert sensors.id == "hexamite" and len(sensors.spheres) >= 1
    nis = got["/viz/ekf/nis"][0]
    assert "hexamite" in nis and nis["hexamite_chi2_95"] == pytest.approx(5.991)
