"""A live system for the tools' tests: ``vind run`` of the simulated planar robot of
``test_run_supervised`` (an IMU, a trilateration position, one EKF) on a free loopback port."""

from __future__ import annotations

import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from tests.integration.test_run_supervised import CONFIG, _free_port
from vind.config import load_config
from vind.errors import DirectoryError
from vind.fusion.plan import build_fusion
from vind.transport.inspection import ToolSession

ROOT = Path(__file__).resolve().parents[2]


@contextmanager
def live_run(tmp_path: Path, *, wait_topics: tuple[str, ...] = ("ekf",)) -> Iterator[str]:
    """Run the system; yields the directory's endpoint once ``wait_topics`` have publishers.

    The filter's kernels are compiled here first: from a cold numba cache the node would
    otherwise spend minutes compiling before its first estimate.
    """
    port = _free_port()
    cfg = tmp_path / "live.yaml"
    # the simulated sensors run long enough for several tools' tests on one system
    text = (CONFIG % {"port": port}).replace("duration_s: 60", "duration_s: 600")
    assert text.count("duration_s: 600") == 2
    # and without the Hexamite's scripted 5 s outage at 30 s, which the tools would rightly
    # name (a missing sensor, a silent topic) if a test's watch fell into it
    text = text.replace(
        "{sensor: hexamite, duration_s: 600}", "{sensor: hexamite, duration_s: 600, outages: false}"
    )
    assert "outages: false" in text
    cfg.write_text(text, encoding="utf-8")
    build_fusion(load_config(cfg), "ekf").core.warm_up()
    endpoint = f"tcp://127.0.0.1:{port}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "vind", "run", str(cfg), "--quiet", "--duration-s", "300"],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 90
        with ToolSession(endpoint, timeout_s=1.0) as session:
            while True:
                if proc.poll() is not None:
                    raise AssertionError(f"vind run ended early: {proc.stderr.read()}")  # type: ignore[union-attr]
                try:
                    have = {t.topic for t in session.topics() if t.publishers}
                except DirectoryError:
                    have = set()
                if set(wait_topics) <= have:
                    break
                if time.monotonic() > deadline:
                    raise AssertionError(f"topics {wait_topics} not published within 90 s: {have}")
                time.sleep(0.2)
        yield endpoint
    finally:
        proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate(timeout=10)
