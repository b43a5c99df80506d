"""Your own sensor program as a Vind node: it publishes Pose2D positions on ``beacon``, which
the filter of ``node.yaml`` fuses (``vind run node.yaml`` starts the filter; this program is
the sensor, ``driver: {kind: external}``).

    python node_sensor.py tcp://127.0.0.1:5550
"""

import math
import sys
import time

import numpy as np

from vind.msg import MessageKind, sensor_message
from vind.node import Node, NodeOptions
from vind.transport.options import DirectoryOptions

endpoint = sys.argv[1] if len(sys.argv) > 1 else "tcp://127.0.0.1:5550"
node = Node("beacon", NodeOptions(directory=DirectoryOptions(endpoint=endpoint)))
pub = node.publisher("beacon", MessageKind.POSE2D)
cov = np.diag([0.05**2, 0.05**2, 1.0])  # x, y [m²]; yaw unused
t0 = time.time()


def measure() -> None:
    """Read the sensor (here: a point on a 2 m circle) and publish it."""
    a = 2.0 * math.pi * (time.time() - t0) / 20.0
    xy = [2.0 * math.cos(a), 2.0 * math.sin(a), math.nan]  # NaN: yaw not measured
    pub.publish(sensor_message(MessageKind.POSE2D, time.time_ns(), xy, cov, source_id="beacon"))


node.timer(0.1, measure)  # 10 Hz, on the node's own thread
node.run_until_signal()  # until Ctrl-C / SIGTERM, then close cleanly
