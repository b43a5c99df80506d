"""Issue 15, item 3: nothing from the directory can crash a node.

A real ``vind directory`` process, a real filter node process with a file limit like a small
robot computer's (512), and registrations listing 1 100 endpoints of the topic the filter
subscribes to: before the fix ``ZMQError: Too many open files`` escaped the node loop (exit 1).
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.support.procs import start_directory
from vind.config import load_config_text
from vind.errors import DirectoryError
from vind.fusion.plan import build_fusion
from vind.msg.directory import NodeRegistration
from vind.transport import DirectoryClient
from vind.transport.directory import MAX_PUBLICATIONS
from vind.transport.links import MAX_CONNECTIONS_PER_TOPIC

ROOT = Path(__file__).resolve().parents[2]

CONFIG = """\
version: 1
directory: {endpoint: "%(endpoint)s", ttl_s: 2.0, refresh_s: 0.5}
topology:
  sensors:
    pose: {message: Pose2D, consumers: {f: measurement}}
  filters:
    f: {}
parameters:
  sensors:
    pose:
      rate_hz: 10
      driver: {kind: replay}
      noise: {diagonal: [1.0e-2, 1.0e-2, 1.0e-2]}
  filters:
    f:
      motion_model: cv2d
      process_noise: {diagonal: [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3]}
"""


def _hostile(name: str, n: int, first_port: int) -> NodeRegistration:
    reg = NodeRegistration(name=name, host="127.0.0.1", pid=1, instance=0x1234_5678_9ABC_DEF1)
    for i in range(n):
        reg.publications.add(
            topic="pose",
            message_type="vind.v1.Pose2D",
            endpoint=f"tcp://127.0.0.1:{first_port + i}",
        )
    return reg


@pytest.mark.integration
def test_a_thousand_endpoints_from_the_directory_do_not_crash_a_filter(
    tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    directory, endpoint = start_directory(ttl_s=2.0)
    cfg_path = tmp_path / "f.yaml"
    cfg_path.write_text(CONFIG % {"endpoint": endpoint}, encoding="utf-8")
    build_fusion(load_config_text(cfg_path.read_text(), str(cfg_path)), "f").core.warm_up()
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    cmd = shlex.join([sys.executable, "-m", "vind.node.launcher", str(cfg_path), "f"])
    node = subprocess.Popen(  # a file limit like a small robot computer's
        ["/bin/sh", "-c", f"ulimit -n 512 && exec {cmd}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
    )
    client = DirectoryClient(endpoint)
    try:
        deadline = time.monotonic() + 60
        while "f" not in {n.name for n in client.list_nodes()}:
            assert node.poll() is None, node.communicate(timeout=5)
            assert time.monotonic() < deadline, "the filter node did not register"
            time.sleep(0.1)
        # one registration beyond the directory's limit is refused with the reason
        with pytest.raises(DirectoryError, match="registration refused: 257 publications"):
            client.register(_hostile("hostile0", MAX_PUBLICATIONS + 1, 20000))
        # five within it: 1 100 endpoints of the filter's topic in all
        for k in range(5):
            client.register(_hostile(f"hostile{k + 1}", 220, 21000 + 220 * k))
        pose = next(t for t in client.lookup(["pose"]) if t.topic == "pose")
        assert len(pose.publishers) == 1100
        time.sleep(2.0)  # the filter looks the topic up and connects (refresh 0.5 s)
        assert node.poll() is None, node.communicate(timeout=5)
        assert "f" in {n.name for n in client.list_nodes()}  # still registered: refreshing
    finally:
        node.terminate()
        try:
            _out, err = node.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            node.kill()
            _out, err = node.communicate()
        client.close()
        directory.close()
    assert node.returncode == 0, err.decode()[-2000:]
    assert b"Too many open files" not in err
    assert f"at most {MAX_CONNECTIONS_PER_TOPIC} are connected".encode() in err
    record_property(
        "figures",
        f"1100 endpoints listed, {MAX_CONNECTIONS_PER_TOPIC} connected, node alive (ulimit -n 512)",
    )
