"""A live estimate topic for the bridges' tests: a directory and one node publishing Estimates.

``EstimateSource`` runs an :class:`~vind.node.InprocSystem` over tcp loopback (random ports):
node ``ekf`` publishes ``Estimate`` messages on topic ``ekf`` at ``rate_hz`` from a thread,
the k-th (k = 0, 1, ...) with state ``x = 0.5 k``, ``y = -k``, stamped ``T0 + k · 10 ms``, so
a receiver can check every value it gets from its sequence number alone.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from vind.msg import Estimate, EstimateData

__all__ = ["T0_NS", "EstimateSource", "expected_state"]

T0_NS = 1_700_000_000_000_000_000
STEP_NS = 10_000_000


def expected_state(k: int) -> tuple[float, float]:
    """(x, y) of the k-th estimate."""
    return 0.5 * k, -1.0 * k


class EstimateSource:
    def __init__(self, rate_hz: float = 50.0) -> None:
        from vind.node import InprocSystem
        from vind.transport import DirectoryClient

        self.system = InprocSystem(kind="tcp", ttl_s=1.5, refresh_s=0.2, status_period_s=0)
        self._stop = threading.Event()
        self.sent = 0
        try:
            node = self.system.node("ekf")
            pub = node.publisher("ekf", Estimate)
            self.system.start()
            self.endpoint = self.system.directory.endpoint

            def publish() -> None:
                period = 1.0 / rate_hz
                while not self._stop.is_set():
                    k = self.sent
                    x, y = expected_state(k)
                    pub.publish(
                        EstimateData(
                            stamp_ns=T0_NS + k * STEP_NS,
                            frame_id="world",
                            child_frame_id="base",
                            filter="ekf",
                            motion_model="cv2d",
                            state_names=("x", "y"),
                            state=np.array([x, y]),
                            covariance_names=("x", "y"),
                            covariance=np.diag([0.01, 0.04]),
                            seq=k,
                        )
                    )
                    self.sent += 1
                    self._stop.wait(period)

            self._thread = threading.Thread(target=publish, name="estimates", daemon=True)
            self._thread.start()
            with DirectoryClient(self.endpoint) as client:
                deadline = time.monotonic() + 10.0
                while "ekf" not in {n.name for n in client.list_nodes()}:
                    if time.monotonic() > deadline:
                        raise AssertionError("the estimate source never registered")
                    time.sleep(0.02)
        except BaseException:
            self.close()
            raise

    def close(self) -> None:
        self._stop.set()
        thread = getattr(self, "_thread", None)
        if thread is not None:
            thread.join(5.0)
        self.system.close()

    def __enter__(self) -> EstimateSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
