"""``vind bridge ros1`` end to end against a real ROS 1 master (Debian's ros-core): a rospy
publisher of sensor_msgs/Imu and nav_msgs/Odometry -> the bridge -> Vind's EKF -> the bridge ->
a rospy subscriber of nav_msgs/Odometry and /tf. Skipped, with the reason, without Debian's
ROS 1 packages (``make deps-system``)."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from vind.config import load_config
from vind.node import InprocSystem
from vind.node.runtime import FilterNode

ROOT = Path(__file__).resolve().parents[2]
DEBIAN_PYTHON = "/usr/bin/python3"

RUN = """\
version: 1
system: {name: ros1-bridge-test}
topology:
  sensors:
    imu: {message: imu, consumers: {ekf: measurement}}
    wheel: {message: Twist3D, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    imu:
      rate_hz: 100
      driver: {kind: external}
      mask: [roll_rate, pitch_rate, yaw_rate]
      use_message_covariance: true
    wheel:
      rate_hz: 20
      driver: {kind: external}
      mask: [vx, vy, vz]
      use_message_covariance: true
  filters:
    ekf:
      type: ekf
      motion_model: omni3d
      two_d: false
      frames: {world: odom, body: base_link}
      process_noise:
        diagonal: [0.05, 0.05, 0.06, 0.03, 0.03, 0.06, 0.025, 0.025, 0.04, 0.01, 0.01, 0.02,
                   0.01, 0.01, 0.015]
      initial_covariance: {scalar_identity: 1.0e-9}
      output_rate_hz: 20
"""

BRIDGE = """\
version: 1
ros1:
  master_uri: %(uri)s
to_vind:
  - ros_topic: /imu/data
    type: sensor_msgs/Imu
    streams: {gyro: imu/gyro, accel: imu/accel}
  - ros_topic: /odom
    type: nav_msgs/Odometry
    streams: {twist: wheel}
to_ros:
  - estimate: ekf
    ros_topic: /vind/odometry
    tf: true
"""

# the test's own ROS 1 participant, written from ROS's conventions with rospy (not Vind's code)
ROS_SIDE = """\
import json, sys, time
import rospy
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Imu
from tf2_msgs.msg import TFMessage

duration_s = float(sys.argv[1])
rospy.init_node("vind_test_side", disable_signals=True)
got, tfs = [], []
def on_odom(m):
    t = m.twist.twist
    got.append([time.time_ns(), m.header.stamp.to_nsec(), m.header.frame_id, m.child_frame_id,
                t.linear.x, t.angular.z, m.pose.pose.orientation.w])
sub = rospy.Subscriber("/vind/odometry", Odometry, on_odom, tcp_nodelay=True)
tf = rospy.Subscriber("/tf", TFMessage,
                      lambda m: tfs.append([m.transforms[0].header.frame_id,
                                            m.transforms[0].child_frame_id]), tcp_nodelay=True)
imu = rospy.Publisher("/imu/data", Imu, queue_size=200, tcp_nodelay=True)
odom = rospy.Publisher("/odom", Odometry, queue_size=200, tcp_nodelay=True)
deadline = time.monotonic() + 60
while time.monotonic() < deadline and not (
    imu.get_num_connections() and odom.get_num_connections() and sub.get_num_connections()
    and tf.get_num_connections()
):
    time.sleep(0.02)
if time.monotonic() >= deadline:
    sys.exit("the bridge did not connect within 60 s")
time.sleep(1.0)  # the bridge's Vind publishers find the filter through the directory
sent = {"imu": 0, "odom": 0}
start = time.monotonic()
k = 0
while time.monotonic() - start < duration_s:
    now = rospy.Time.now()
    m = Imu()
    m.header.stamp, m.header.frame_id = now, "base_link"
    m.orientation_covariance[0] = -1  # no orientation: ROS's convention
    m.angular_velocity.z = 0.1
    m.angular_velocity_covariance = [1e-4, 0, 0, 0, 1e-4, 0, 0, 0, 1e-4]
    m.linear_acceleration.z = 9.81
    m.linear_acceleration_covariance = [1e-2, 0, 0, 0, 1e-2, 0, 0, 0, 1e-2]
    imu.publish(m)
    sent["imu"] += 1
    if k % 5 == 0:
        o = Odometry()
        o.header.stamp, o.header.frame_id, o.child_frame_id = now, "odom", "base_link"
        o.pose.covariance[0] = -1  # wheel odometry: the twist only
        o.twist.twist.linear.x = 1.0
        o.twist.covariance = [1e-3 if i % 7 == 0 else 0.0 for i in range(36)]
        odom.publish(o)
        sent["odom"] += 1
    k += 1
    time.sleep(max(0.0, start + k * 0.01 - time.monotonic()))
time.sleep(1.0)
print(json.dumps({"sent": sent, "got": got, "tf": tfs}))
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _ros1_missing() -> str | None:
    if shutil.which("rosmaster") is None:
        return "Debian's ROS 1 master (package ros-core; make deps-system) is not installed"
    if not Path(DEBIAN_PYTHON).exists():
        return f"{DEBIAN_PYTHON} (Debian's Python, where rospy lives) is missing"
    probe = subprocess.run(
        [DEBIAN_PYTHON, "-c", "import rospy, zmq, nav_msgs.msg, sensor_msgs.msg, tf2_msgs.msg"],
        capture_output=True,
        check=False,
        timeout=60,
    )
    if probe.returncode != 0:
        return (
            "Debian's python3-rospy, python3-zmq and the message packages (make deps-system) "
            "are not importable by /usr/bin/python3"
        )
    return None


@pytest.fixture
def ros_master(tmp_path: Path) -> Any:
    why = _ros1_missing()
    if why is not None:
        pytest.skip(why)
    port = _free_port()
    env = dict(
        os.environ,
        ROS_HOME=str(tmp_path / "ros"),
        ROS_LOG_DIR=str(tmp_path / "ros" / "log"),
        ROS_HOSTNAME="localhost",
        ROS_MASTER_URI=f"http://localhost:{port}",
    )
    env.pop("PYTHONPATH", None)
    master = subprocess.Popen(
        ["rosmaster", "--core", "-p", str(port)],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 30
        while True:  # ready when it answers (rostopic list exits 0)
            r = subprocess.run(
                ["rostopic", "list"], env=env, capture_output=True, check=False, timeout=30
            )
            if r.returncode == 0:
                break
            if time.monotonic() > deadline or master.poll() is not None:
                raise AssertionError(f"rosmaster on port {port} not ready: {r.stderr!r}")
            time.sleep(0.2)
        yield env
    finally:
        master.terminate()
        master.wait(10)


@pytest.mark.integration
@pytest.mark.slow
def test_rospy_imu_and_odometry_through_the_filter_back_to_rospy(
    ros_master: dict[str, str], tmp_path: Path
) -> None:
    env = ros_master
    cfg_path = tmp_path / "run.yaml"
    cfg_path.write_text(RUN, encoding="utf-8")
    bridge_cfg = tmp_path / "bridge.yaml"
    bridge_cfg.write_text(BRIDGE % {"uri": env["ROS_MASTER_URI"]}, encoding="utf-8")
    side = tmp_path / "ros_side.py"
    side.write_text(ROS_SIDE, encoding="utf-8")
    cfg = load_config(cfg_path)
    duration_s = 5.0
    with InprocSystem(kind="tcp", status_period_s=0) as system:
        FilterNode(system.node("ekf"), cfg, "ekf")  # compiles its kernels first
        system.start()
        vind_env = dict(env, PYTHONPATH=str(ROOT / "src"))
        bridge = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "vind",
                "bridge",
                "ros1",
                str(bridge_cfg),
                "--directory",
                system.directory.endpoint,
                "--duration-s",
                "120",
            ],
            env=vind_env,
            cwd=tmp_path,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            ros = subprocess.run(
                [DEBIAN_PYTHON, str(side), str(duration_s)],
                env=env,
                capture_output=True,
                text=True,
                check=False,
                timeout=120,
            )
        finally:
            bridge.send_signal(signal.SIGTERM)
            out, err = bridge.communicate(timeout=30)
    assert ros.returncode == 0, (ros.stderr, err)
    assert bridge.returncode == 0, err
    result = json.loads(ros.stdout)
    sent, got, tfs = result["sent"], result["got"], result["tf"]
    # every message rospy sent reached the bridge and was published on Vind's topics
    table = [line.split() for line in out.splitlines()[1:]]
    rows = {tuple(w[:-1]): int(w[-1]) for w in table if w[0] in ("ros", "vind") and w[-1].isdigit()}
    assert rows[("ros", "->", "vind", "/imu/data")] == sent["imu"]
    assert rows[("ros", "->", "vind", "/odom")] == sent["odom"]
    assert rows[("vind", "topic", "imu/gyro")] == sent["imu"]
    assert rows[("vind", "topic", "wheel")] == sent["odom"]
    # the filter's estimates came back as Odometry (20 Hz for 5 s: about 100) and /tf
    assert len(got) >= 40, (len(got), out)
    assert len(tfs) >= 40 and all(t == ["odom", "base_link"] for t in tfs)
    assert all(g[2:4] == ["odom", "base_link"] for g in got)
    stamp_rate_hz = (len(got) - 1) / ((got[-1][1] - got[0][1]) * 1e-9)
    assert 10 < stamp_rate_hz < 30, stamp_rate_hz
    # ... and they are the fusion of what was sent: vx from the wheel, yaw rate from the gyro
    _, _, _, _, vx, wz, _ = got[-1]
    assert abs(vx - 1.0) < 0.05 and abs(wz - 0.1) < 0.02, got[-1]
    latency_ms = sorted((g[0] - g[1]) * 1e-6 for g in got)
    print(
        f"ROS 1 bridge: sent imu {sent['imu']} odom {sent['odom']} in {duration_s} s; "
        f"estimates received {len(got)} at {stamp_rate_hz:.1f} Hz; latency from the estimate's "
        f"stamp to rospy: median {latency_ms[len(latency_ms) // 2]:.1f} ms, "
        f"95% {latency_ms[int(0.95 * (len(latency_ms) - 1))]:.1f} ms"
    )
    print(out)
