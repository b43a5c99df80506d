"""Issue 15, item 4: the supervisor's death takes its nodes, and the directory survives a
client flood. Real ``vind run`` and ``vind directory`` processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from tests.integration.test_run_supervised import CONFIG, _free_port
from tests.support.procs import start_directory
from vind.config import load_config
from vind.fusion.plan import build_fusion
from vind.transport import DirectoryClient

ROOT = Path(__file__).resolve().parents[2]
FLOOD = Path(__file__).with_name("_flood.py")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by whoever adopted it) counts as gone
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.integration
@pytest.mark.xdist_group("vind-run")
def test_sigkill_of_vind_run_takes_its_nodes(
    tmp_path: Path, record_property: Callable[[str, object], None]
) -> None:
    port = _free_port()
    cfg = tmp_path / "run.yaml"
    cfg.write_text(CONFIG % {"port": port}, encoding="utf-8")
    build_fusion(load_config(cfg), "ekf").core.warm_up()  # a cold cache is not a hang
    run = subprocess.Popen(
        [sys.executable, "-m", "vind", "run", str(cfg), "--quiet", "--duration-s", "120"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=ROOT,
    )
    pids: list[int] = []
    try:
        with DirectoryClient(f"tcp://127.0.0.1:{port}") as client:
            deadline = time.monotonic() + 90
            while len(pids) < 3:
                assert run.poll() is None, "vind run ended early"
                assert time.monotonic() < deadline, "the nodes did not register"
                time.sleep(0.3)
                try:
                    pids = [n.pid for n in client.list_nodes()]
                except Exception:  # the directory is not up yet
                    pids = []
        run.send_signal(signal.SIGKILL)
        run.wait(timeout=10)
        t_kill = time.monotonic()
        deadline = time.monotonic() + 15
        while any(_alive(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        left = [p for p in pids if _alive(p)]
        # before the fix every node went on running, unsupervised
        assert not left, f"nodes still running after vind run was killed: {left}"
        took = time.monotonic() - t_kill
        record_property("figures", f"{len(pids)} nodes gone {took:.2f} s after SIGKILL")
    finally:
        if run.poll() is None:
            run.kill()
        for p in pids:
            if _alive(p):
                os.kill(p, signal.SIGKILL)


@pytest.mark.integration
def test_the_directory_survives_a_four_client_ping_flood(
    record_property: Callable[[str, object], None],
) -> None:
    seconds = float(os.environ.get("VIND_FLOOD_S", "8"))
    directory, endpoint = start_directory(ttl_s=2.0)
    try:
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
        floods = [
            subprocess.Popen(
                [sys.executable, str(FLOOD), endpoint, str(seconds)],
                stdout=subprocess.PIPE,
                env=env,
            )
            for _ in range(4)
        ]
        sent = sum(int(f.communicate(timeout=seconds + 60)[0] or 0) for f in floods)
        assert sent > 0
        assert directory.popen.poll() is None, "the directory died under the flood"
        with DirectoryClient(endpoint) as client:  # and still answers
            client.ping()
        record_property("figures", f"4 clients x {seconds:g} s: {sent} pings, directory alive")
    finally:
        directory.close()
