"""A client flooding a directory for the reliability tests: DEALER sockets that connect with
short ZMTP heartbeats, send pings without reading the replies and close at once, alternating
with raw TCP connections that send half a ZMTP greeting and reset. Prints how many it sent.

    python _flood.py ENDPOINT SECONDS
"""

from __future__ import annotations

import socket
import struct
import sys
import time

import zmq

from vind.msg.directory import DirectoryRequest


def main() -> int:
    endpoint, seconds = sys.argv[1], float(sys.argv[2])
    host, port = endpoint.removeprefix("tcp://").rsplit(":", 1)
    req = DirectoryRequest()
    req.ping.SetInParent()
    data = req.SerializeToString()
    ctx = zmq.Context()
    end = time.monotonic() + seconds
    sent = 0
    k = 0
    while time.monotonic() < end:
        k += 1
        if k % 2:
            raw = socket.socket()
            raw.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
            try:
                raw.connect((host, int(port)))
                raw.send(b"\xff" + b"\0" * 8 + b"\x7f\x03\x00NULL")
            except OSError:
                pass
            raw.close()
            continue
        d = ctx.socket(zmq.DEALER)
        d.setsockopt(zmq.LINGER, 0)
        d.setsockopt(zmq.HEARTBEAT_IVL, 10)
        d.setsockopt(zmq.HEARTBEAT_TIMEOUT, 20)
        d.connect(endpoint)
        for _ in range(50):
            try:
                d.send(data, zmq.NOBLOCK)
            except zmq.Again:
                break
            sent += 1
        d.close(0)
    ctx.term()
    print(sent)
    return 0


if __name__ == "__main__":
    sys.exit(main())
