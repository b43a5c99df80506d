"""The design's Figure 2 system under ``vind run``: the ArduIMU's sensor node runs the Mahony
observer (producer: mahony) and publishes headings that the EKF fuses, live, in other processes.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.integration.test_run_supervised import _free_port
from vind.config import load_config
from vind.fusion.plan import build_fusion
from vind.msg import Estimate, MessageKind
from vind.node import Node, NodeOptions
from vind.observers import MahonyConfig, mahony_run
from vind.transport.options import DirectoryOptions

ROOT = Path(__file__).resolve().parents[2]
FIGURE2 = ROOT / "examples" / "pioneer" / "figure2.yaml"


@pytest.mark.integration
@pytest.mark.xdist_group("vind-run")
def test_figure2_runs_live() -> None:
    config = load_config(FIGURE2)
    # compile (or load) the kernels here first: from a cold cache the nodes would otherwise
    # spend minutes compiling before the first message
    build_fusion(config, "ekf").core.warm_up()
    mahony_run(np.zeros((3, 3)), np.tile([0.0, 0.0, 9.81], (3, 1)), 0.01, config=MahonyConfig())
    port = _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "vind", "run", str(FIGURE2), "--quiet", "--duration-s", "300",
         "--directory", f"tcp://127.0.0.1:{port}"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    headings: list[Any] = []
    estimates: list[Any] = []
    opts = NodeOptions(
        directory=DirectoryOptions(endpoint=f"tcp://127.0.0.1:{port}"), status_period_s=0
    )
    try:
        with Node("vind-tool", opts) as node:
            node.subscribe(
                config.sensor("arduimu_attitude").topic, headings.append, MessageKind.POSE2D
            )
            node.subscribe(config.filter("ekf").topic, estimates.append, Estimate)
            # each node simulates its sensor's whole run before it publishes (seconds; minutes
            # on a machine loaded many times over), and a paced driver skips what is past
            node.spin_until(lambda: len(headings) >= 5 and len(estimates) >= 5, timeout_s=240)
    finally:
        proc.terminate()
        _out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert "failed" not in err
    h = headings[-1]
    assert h.kind is MessageKind.POSE2D and h.mask == 0b100  # the heading only
    assert np.isfinite(h.values[2]) and h.covariance[2, 2] > 0.0
    assert estimates[-1].stamp_ns > estimates[0].stamp_ns
