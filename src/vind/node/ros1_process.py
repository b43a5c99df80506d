"""The ROS 1 side of ``vind bridge ros1``: a self-contained program run by Debian's Python.

ROS 1's Python modules (rospy and the message packages, Debian's ``python3-rospy`` …) live in
the system's Python, whose protobuf may be too old for Vind's generated code, so this file
imports nothing of Vind: ``vind bridge ros1`` (:mod:`vind.node.ros_bridge`) starts it as
``/usr/bin/python3 ros1_process.py SPEC_JSON`` and talks to it over two ZeroMQ sockets in JSON,
which both Pythons read (Debian's ``python3-zmq``). JSON keeps float64 values exact (Python
writes the shortest repr that reads back to the same bits) and writes NaN as ``NaN``.

From ROS: each subscribed message becomes ``{"op": "msg", "i": <subscription index>,
"stamp_ns", "frame", "child", "status", "body": [...], "recv_ns"}`` with the body flattened
in the order the spec gives (the bag reader's layout, ``vind.interop.rosbag.ROS_CONVERSIONS``),
pushed to ``to_vind``. To ROS: ``{"op": "odom", "i": <publication index>, ...}`` from
``from_vind`` is published as ``nav_msgs/Odometry`` and, if the publication asks for it, as a
transform on ``/tf``. The program says ``{"op": "ready"}`` once its subscriptions and
publications exist, ``{"op": "error", "message"}`` before it exits on an error, and exits on
SIGTERM or when its parent process is gone.
"""

from __future__ import annotations

import json
import os
import queue
import signal
import sys
import threading
import time
from typing import Any

_PARENT = os.getppid()


def _values(msg: Any, path: str) -> list[float]:
    """A body field's float values: ``a.b.xyz`` / ``.xyzw`` (vector or quaternion
    components), or a number or an array."""
    head, _, last = path.rpartition(".")
    if last in ("xyz", "xyzw"):
        obj = msg
        for name in head.split("."):
            obj = getattr(obj, name)
        return [float(getattr(obj, c)) for c in last]
    obj = msg
    for name in path.split("."):
        obj = getattr(obj, name)
    if isinstance(obj, int | float):
        return [float(obj)]
    return [float(v) for v in obj]


def _message_class(type_name: str) -> Any:
    """``sensor_msgs/Imu`` (or ``sensor_msgs/msg/Imu``) -> the rospy class."""
    import importlib

    pkg, _, name = type_name.replace("/msg/", "/").partition("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def main(argv: list[str]) -> int:
    spec = json.loads(argv[1])
    import zmq

    ctx = zmq.Context()
    out = ctx.socket(zmq.PUSH)
    out.setsockopt(zmq.LINGER, 500)
    out.connect(spec["to_vind"])
    inbound = ctx.socket(zmq.PULL)
    inbound.setsockopt(zmq.LINGER, 0)
    inbound.connect(spec["from_vind"])
    try:
        import rospy
        from geometry_msgs.msg import TransformStamped
        from nav_msgs.msg import Odometry
        from tf2_msgs.msg import TFMessage
    except ImportError as err:
        out.send_string(
            json.dumps(
                {
                    "op": "error",
                    "message": f"{sys.executable} cannot import ROS 1 ({err}); install Debian's "
                    "ros-core python3-rospy python3-nav-msgs python3-sensor-msgs "
                    "python3-geometry-msgs python3-tf2-msgs (make deps-system)",
                }
            )
        )
        out.close()
        ctx.term()
        return 2
    # rospy's callbacks run on its own threads; a ZeroMQ socket is used by one thread only, so
    # they hand the messages to the main thread through a queue
    pending: queue.Queue[str] = queue.Queue()
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    rospy.init_node(spec.get("node_name", "vind_bridge"), anonymous=False, disable_signals=True)

    def callback_for(i: int, paths: list[str], prefix: str) -> Any:
        def on_message(msg: Any) -> None:
            recv_ns = time.time_ns()
            body: list[float] = []
            for p in paths:
                body += _values(msg, p)
            h = msg.header
            pending.put(
                json.dumps(
                    {
                        "op": "msg",
                        "i": i,
                        "stamp_ns": int(h.stamp.to_nsec()),
                        "frame": h.frame_id,
                        "child": msg.child_frame_id if prefix == "child_frame_id" else "",
                        "status": int(msg.status.status) if prefix == "navsat_status" else 0,
                        "body": body,
                        "recv_ns": recv_ns,
                    }
                )
            )

        return on_message

    subscribers = [
        rospy.Subscriber(
            s["topic"],
            _message_class(s["type"]),
            callback_for(i, s["body"], s.get("prefix", "")),
            queue_size=int(s.get("queue_size", 100)),
            tcp_nodelay=True,
        )
        for i, s in enumerate(spec["subscribe"])
    ]
    publishers = [
        rospy.Publisher(p["topic"], Odometry, queue_size=int(p.get("queue_size", 10)))
        for p in spec["publish"]
    ]
    tf_pub = None
    if any(p.get("tf") for p in spec["publish"]):
        tf_pub = rospy.Publisher("/tf", TFMessage, queue_size=100)
    out.send_string(json.dumps({"op": "ready", "subscribers": len(subscribers)}))
    poller = zmq.Poller()
    poller.register(inbound, zmq.POLLIN)
    while not stop.is_set() and not rospy.is_shutdown() and os.getppid() == _PARENT:
        while True:
            try:
                out.send_string(pending.get_nowait())
            except queue.Empty:
                break
        if not poller.poll(2):
            continue
        m = json.loads(inbound.recv_string())
        if m.get("op") != "odom":
            continue
        pub_spec = spec["publish"][m["i"]]
        stamp = rospy.Time(m["stamp_ns"] // 1_000_000_000, m["stamp_ns"] % 1_000_000_000)
        o = Odometry()
        o.header.stamp = stamp
        o.header.frame_id = m["frame_id"]
        o.child_frame_id = m["child_frame_id"]
        p, q = m["position"], m["orientation_xyzw"]
        o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.position.z = p
        ori = o.pose.pose.orientation
        ori.x, ori.y, ori.z, ori.w = q
        o.pose.covariance = m["pose_covariance"]
        t = m["twist"]
        lin, ang = o.twist.twist.linear, o.twist.twist.angular
        lin.x, lin.y, lin.z, ang.x, ang.y, ang.z = t
        o.twist.covariance = m["twist_covariance"]
        publishers[m["i"]].publish(o)
        if tf_pub is not None and pub_spec.get("tf"):
            tr = TransformStamped()
            tr.header.stamp = stamp
            tr.header.frame_id = m["frame_id"]
            tr.child_frame_id = m["child_frame_id"]
            tr.transform.translation.x, tr.transform.translation.y = p[0], p[1]
            tr.transform.translation.z = p[2]
            r = tr.transform.rotation
            r.x, r.y, r.z, r.w = q
            tf_pub.publish(TFMessage(transforms=[tr]))
    rospy.signal_shutdown("vind bridge stops")
    out.close()
    inbound.close()
    ctx.term()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
