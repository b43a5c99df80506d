"""``vind run`` start-up: the time until every topic of a six-process system has its publisher.

Target (issue "Real sensors and an honest runtime"): every topic of the six-process simulated
Pioneer (``examples/pioneer/xsens_both.yaml``: five sensor nodes and one filter node, plus the
directory in the supervisor) has its publisher registered **≤ 3 s** after ``vind run`` starts,
with a cold and with a warm numba cache. ROS 1's roslaunch of six Python nodes takes about
2-3 s on this machine (the issue's figure; roscore is not part of this benchmark).

Measured from outside, as a user sees it: ``vind run`` is started as a fresh process with its
own ``NUMBA_CACHE_DIR`` and the directory is polled every 20 ms through the tools' client.

* ``topics_all_cold_s`` / ``topics_all_warm_s``: until every sensor topic and the filter's
  estimate topic have a publisher (empty cache / the same cache again);
* ``estimate_first_cold_s`` / ``estimate_first_warm_s``: until the first estimate arrives at
  a subscriber (the filter node compiles, or loads, its kernels before it estimates);
* ``floor_six_interpreters_s``: six fresh interpreters importing what a node process imports
  (``vind.node.runtime``, ``vind.config``) in parallel: what six Python processes pay before
  any work of their own;
* ``roslaunch_six_nodes_s`` (the anchor, when Debian's ROS 1 is installed): ``roslaunch`` of six
  Python nodes (``rostopic pub``) against a rosmaster already running, until the master lists
  all six topics; ``ratio_warm_to_roslaunch`` is Vind's warm figure over it.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "examples" / "pioneer" / "xsens_both.yaml"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _expected_topics() -> set[str]:
    from vind.config import load_config

    cfg = load_config(CONFIG)
    topics = {st.topic for s in cfg.sensors() for st in s.streams}
    return topics | {f.topic for f in cfg.filters()}


def _one_start(cache: str | None, timeout_s: float) -> tuple[float, float]:
    """(seconds until every topic has a publisher, seconds until the first estimate)."""
    from vind.errors import ReceiveTimeout
    from vind.msg import Estimate
    from vind.node import Node, NodeOptions
    from vind.transport import DirectoryOptions
    from vind.transport.inspection import ToolSession

    expected = _expected_topics()
    port = _free_port()
    endpoint = f"tcp://127.0.0.1:{port}"
    env = dict(os.environ)
    if cache is not None:  # None: numba's default cache (next to the sources)
        env["NUMBA_CACHE_DIR"] = cache
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "vind", "run", str(CONFIG), "--quiet", "--directory", endpoint],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    t_topics = float("nan")
    t_estimate = float("nan")
    try:
        while time.perf_counter() - t0 < timeout_s and proc.poll() is None:
            try:
                with ToolSession(endpoint, timeout_s=0.2, name="bench-startup") as session:
                    published = {t.topic for t in session.topics() if t.publishers}
            except Exception:  # the directory is not up yet
                published = set()
            if expected <= published:
                t_topics = time.perf_counter() - t0
                break
            time.sleep(0.02)
        got: list[Any] = []
        opts = NodeOptions(directory=DirectoryOptions(endpoint=endpoint), status_period_s=0)
        with Node("bench-startup-sub", opts) as node:
            node.subscribe("ekf", got.append, Estimate)
            left = timeout_s - (time.perf_counter() - t0)
            try:
                node.spin_until(lambda: len(got) > 0, timeout_s=max(left, 0.1))
                t_estimate = time.perf_counter() - t0
            except ReceiveTimeout:
                pass  # reported as NaN
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
    return t_topics, t_estimate


def _floor() -> float:
    t0 = time.perf_counter()
    code = "import vind.node.runtime, vind.config"
    procs = [subprocess.Popen([sys.executable, "-c", code], cwd=ROOT) for _ in range(6)]
    for p in procs:
        p.wait()
    return time.perf_counter() - t0


LAUNCH = """<launch>
%s
</launch>
"""
NODE = (
    '  <node name="pub%d" pkg="rostopic" type="rostopic" '
    'args="pub -r 10 /bench%d std_msgs/Empty" output="log"/>'
)


def _roslaunch_six() -> float:
    """Seconds from ``roslaunch`` to the master listing six nodes' topics (NaN: no ROS 1)."""
    import shutil
    import xmlrpc.client

    if shutil.which("roslaunch") is None or shutil.which("rosmaster") is None:
        return float("nan")
    with tempfile.TemporaryDirectory(prefix="vind-bench-ros-") as tmp:
        port = _free_port()
        uri = f"http://localhost:{port}"
        env = {
            **os.environ,
            "ROS_HOME": tmp,
            "ROS_LOG_DIR": tmp,
            "ROS_HOSTNAME": "localhost",
            "ROS_MASTER_URI": uri,
        }
        # Debian's ROS runs under the system Python, not this venv's
        env.pop("PYTHONPATH", None)
        env["PATH"] = "/usr/bin:/bin"
        master = subprocess.Popen(
            ["rosmaster", "--core", "-p", str(port)],
            env=env,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        launch = Path(tmp) / "six.launch"
        launch.write_text(LAUNCH % "\n".join(NODE % (i, i) for i in range(6)))
        proxy = xmlrpc.client.ServerProxy(uri)
        try:
            while True:
                try:
                    proxy.getSystemState("/bench")
                    break
                except OSError:
                    time.sleep(0.05)
            t0 = time.perf_counter()
            rl = subprocess.Popen(
                ["roslaunch", str(launch)],
                env=env,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            want = {f"/bench{i}" for i in range(6)}
            elapsed = float("nan")
            while time.perf_counter() - t0 < 60:
                state: Any = proxy.getPublishedTopics("/bench", "")
                if want <= {topic for topic, _type in state[2]}:
                    elapsed = time.perf_counter() - t0
                    break
                time.sleep(0.02)
            rl.terminate()
            rl.wait(timeout=30)
            return elapsed
        finally:
            master.terminate()
            master.wait(timeout=30)


def run() -> dict[str, float]:
    out: dict[str, float] = {"floor_six_interpreters_s": _floor()}
    out["roslaunch_six_nodes_s"] = _roslaunch_six()
    with tempfile.TemporaryDirectory(prefix="vind-bench-run-") as cache:
        out["topics_all_cold_s"], out["estimate_first_cold_s"] = _one_start(cache, 600.0)
        warm = [_one_start(cache, 120.0) for _ in range(3)]
    out["topics_all_warm_s"] = sorted(w[0] for w in warm)[1]
    out["estimate_first_warm_s"] = sorted(w[1] for w in warm)[1]
    out["ratio_warm_to_roslaunch"] = out["topics_all_warm_s"] / out["roslaunch_six_nodes_s"]
    return out


if __name__ == "__main__":
    for key, value in run().items():
        print(f"{key:32s} {value:8.2f}")
