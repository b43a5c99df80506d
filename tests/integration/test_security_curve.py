"""Real processes with CURVE: an unauthorised publisher whose messages are all rejected, a plain
client that cannot read an encrypted topic nor talk to the secure directory."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.procs import Proc, start_directory
from vind.errors import DirectoryError, ReceiveTimeout
from vind.msg import MessageKind
from vind.transport import (
    DirectoryClient,
    DirectoryOptions,
    SecurityOptions,
    Subscriber,
    TransportOptions,
    generate_keys,
)

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("keys")
    for name in ("cam", "rogue", "ekf", "tool"):
        generate_keys(d, name)
    subprocess.run(  # and one through the command line
        [sys.executable, "-m", "vind", "keys", "generate", "directory", "--dir", str(d)],
        check=True,
        capture_output=True,
    )
    return d


@pytest.fixture
def secure_directory(keys: Path) -> Iterator[str]:
    proc, endpoint = start_directory(ttl_s=2.0, extra=["--secure", "--keys-dir", str(keys)])
    try:
        yield endpoint
    finally:
        proc.close()


def _args(name: str, endpoint: str, keys: Path, *extra: str) -> list[str]:
    return ["--name", name, "--directory", endpoint, "--keys-dir", str(keys), *extra]


def test_unauthorised_publisher_rejected(secure_directory: str, keys: Path) -> None:
    policy = json.dumps({"pose": ["cam"]})
    with (
        Proc(["sub", *_args("ekf", secure_directory, keys, "--publishers", policy)]) as sub,
        Proc(["pub", *_args("cam", secure_directory, keys, "--rate", "200")]) as cam,
        Proc(["pub", *_args("rogue", secure_directory, keys, "--rate", "200")]) as rogue,
    ):
        cam.wait_for(lambda ln: ln["event"] == "ready")
        rogue.wait_for(lambda ln: ln["event"] == "ready")
        st = sub.stats_where(
            lambda s: s["received"] >= 100 and s["rejected_unauthorised"] >= 100, 10
        )
        assert sorted(st["connected"]) == ["cam", "rogue"]
        assert st["publishers"] == ["cam"]  # the generic subscription too: rogue rejected
        assert "'rogue' may not publish 'pose'" in st["last_error"]
        later = sub.fresh_stats()
        rogue_sent, cam_sent = rogue.fresh_stats()["sent"], cam.fresh_stats()["sent"]
        # every rogue message that arrived was rejected; none was handed on
        assert later["rejected_unauthorised"] <= rogue_sent
        assert later["received"] <= cam_sent
        assert later["lost"] == 0


def test_plain_client_cannot_read_an_encrypted_topic(secure_directory: str, keys: Path) -> None:
    with Proc(["pub", *_args("cam", secure_directory, keys, "--rate", "200")]) as cam:
        endpoint = cam.wait_for(lambda ln: ln["event"] == "ready")["endpoint"]
        opts = DirectoryOptions(endpoint=secure_directory, request_timeout_s=0.3, retries=1)
        sec = SecurityOptions(enabled=True, keys_dir=keys, key_name="tool")
        with DirectoryClient(opts, security=sec, name="tool") as tool:
            # "ready" is printed once the socket is bound; its registration may follow a moment
            # later, so look up until the publisher is there
            deadline = time.monotonic() + 10.0
            while not (entries := tool.lookup("pose")) or not entries[0].publishers:
                assert time.monotonic() < deadline, "the publisher never registered"
                time.sleep(0.05)
            (pose,) = entries
            assert pose.publishers[0].endpoint == endpoint and pose.publishers[0].secure
        with DirectoryClient(opts) as plain_client, pytest.raises(DirectoryError):
            plain_client.lookup("pose")
        import zmq

        ctx: zmq.Context[zmq.Socket[bytes]] = zmq.Context()
        plain = Subscriber(ctx, "pose", MessageKind.POSE2D, options=TransportOptions())
        try:
            plain.connect(endpoint)
            with pytest.raises(ReceiveTimeout):
                plain.recv(1.0)
            assert plain.stats.messages == 0 and plain.stats.bytes == 0
        finally:
            plain.close()
            ctx.destroy(linger=0)
        assert cam.fresh_stats()["sent"] > 100
