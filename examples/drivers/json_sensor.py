"""A sensor program of your own for the ``process`` driver: one JSON message per line.

It stands for whatever reads your hardware (a vendor SDK, a USB HID device, a camera's
tracker): here a robot driving a 2 m circle once every 20 s, seen by a position sensor at
10 Hz with 5 cm of noise. Only the standard library: the program knows nothing of Vind.

    python json_sensor.py [--rate-hz 10] [--bad-every 0]

``--bad-every N`` writes a malformed line every N messages (the driver counts and skips it).
"""

from __future__ import annotations

import argparse
import json
import math
import random
import sys
import time


def main() -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--rate-hz", type=float, default=10.0)
    p.add_argument("--bad-every", type=int, default=0)
    args = p.parse_args()
    rng = random.Random(1)
    t0 = time.time()
    n = 0
    while True:
        t = time.time() - t0
        a = 2.0 * math.pi * t / 20.0
        x = 2.0 * math.cos(a) + rng.gauss(0.0, 0.05)
        y = 2.0 * math.sin(a) + rng.gauss(0.0, 0.05)
        # values of a Pose2D: x, y, yaw; null = not measured (this sensor has no heading)
        print(json.dumps({"values": [x, y, None], "stamp_ns": time.time_ns()}), flush=True)
        n += 1
        if args.bad_every and n % args.bad_every == 0:
            print("this line is not JSON", flush=True)
        time.sleep(1.0 / args.rate_hz)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (KeyboardInterrupt, BrokenPipeError):
        sys.exit(0)
