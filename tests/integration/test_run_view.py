"""``vind run``'s live view, as a user sees it at the end of a run: each filter's status in
words (as ``vind top`` names it), never the bare flag number of the estimate."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from tests.integration.test_run_supervised import CONFIG, _free_port
from vind.config import load_config
from vind.fusion.plan import build_fusion

pytestmark = [
    pytest.mark.integration,
    pytest.mark.xdist_group("vind-run"),
    pytest.mark.timeout(180),
]

ROOT = Path(__file__).resolve().parents[2]


def test_the_live_view_names_each_filters_status(tmp_path: Path) -> None:
    cfg = tmp_path / "robot.yaml"
    cfg.write_text(CONFIG % {"port": _free_port()}, encoding="utf-8")
    build_fusion(load_config(cfg), "ekf").core.warm_up()  # no minutes of compiling in the node
    r = subprocess.run(
        [sys.executable, "-m", "vind", "run", str(cfg), "--duration-s", "8"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=150,
        env={**os.environ, "COLUMNS": "160"},
        check=False,
    )
    assert r.returncode == 0, r.stderr
    rows = [ln for ln in r.stdout.splitlines() if re.match(r"^\W*ekf\s*│\s*\d", ln)]
    assert rows, r.stdout
    cells = [c.strip() for c in rows[-1].split("│")]
    # filter, stamp, position, status, missing, fused / rejected
    status = cells[4]
    assert status in ("OK", "initialising", "sensor missing", "degraded", "unobservable"), cells
