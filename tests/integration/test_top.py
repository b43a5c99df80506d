"""vind top in tmux against a live vind run: it shows the nodes, topics and the filter's
status by name, updates live, and quits cleanly on q and on Ctrl-C."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from tests.integration._live import ROOT, live_run

pytestmark = [
    pytest.mark.integration,
    pytest.mark.xdist_group("vind-run"),
    pytest.mark.skipif(shutil.which("tmux") is None, reason="needs tmux (Debian package tmux)"),
]


class Tmux:
    """A private tmux server (own socket name and TMUX_TMPDIR)."""

    def __init__(self, tmp: Path) -> None:
        self.name = f"vind-top-{os.getpid()}-{time.monotonic_ns() % 10**6}"
        self.env = {**os.environ, "TMUX_TMPDIR": str(tmp)}
        self.env.pop("TMUX", None)

    def __call__(self, *args: str) -> str:
        r = subprocess.run(
            ["tmux", "-L", self.name, *args],
            capture_output=True,
            text=True,
            env=self.env,
            timeout=10,
            check=True,
        )
        return r.stdout

    def pane(self) -> str:
        return self("capture-pane", "-p", "-t", "t")

    def wait_for(self, ok: Callable[[str], bool], timeout_s: float, what: str) -> str:
        deadline = time.monotonic() + timeout_s
        while True:
            text = self.pane()
            if ok(text):
                return text
            if time.monotonic() > deadline:
                raise AssertionError(f"{what} not seen within {timeout_s} s; pane:\n{text}")
            time.sleep(0.2)


@pytest.fixture
def tmux(tmp_path: Path) -> Iterator[Tmux]:
    t = Tmux(tmp_path)
    try:
        yield t
    finally:
        subprocess.run(
            ["tmux", "-L", t.name, "kill-server"], env=t.env, capture_output=True, check=False
        )


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """One live system for the module's tests (starting one takes most of their time)."""
    tmp = tmp_path_factory.mktemp("live")
    with live_run(tmp, wait_topics=("ekf", "hexamite", "xsens/gyro")) as endpoint:
        yield endpoint


def _start_top(tmux: Tmux, endpoint: str) -> None:
    cmd = (
        # rich takes its width from COLUMNS first: the pane's size, whatever the load
        f"cd {ROOT} && COLUMNS=150 LINES=45 {sys.executable} -m vind top --directory {endpoint}"
        " --interval-s 0.5"
        "; echo TOP-EXIT=$?; sleep 60"
    )
    tmux("new-session", "-d", "-s", "t", "-x", "150", "-y", "45", cmd)


def _ekf_row(text: str) -> str:
    return next((ln for ln in text.splitlines() if re.match(r"^\W*ekf\s", ln)), "")


def test_top_shows_a_live_run_and_quits_on_q(live: str, tmux: Tmux) -> None:
    _start_top(tmux, live)
    # every node with its health, the filter by name, its sensors' topics with their rates
    text = tmux.wait_for(
        lambda t: (
            all(n in t for n in ("xsens", "hexamite", "ekf/diagnostics"))
            and re.search(r"ekf\W+(OK|sensor missing|unobservable|initialising)\W", t) is not None
            and re.search(r"xsens/gyro\W+Twist3D\W+\d+\.\d", t) is not None
            and re.search(r"xsens\W+localhost\W+\d+\W+OK", t) is not None
        ),
        60,
        "nodes, topics and the filter's status",
    )
    assert "vind top · directory " + live in text
    gyro = next(ln for ln in text.splitlines() if "xsens/gyro" in ln)
    rate = float(re.split(r"[\s│]+", gyro.split("Twist3D")[1].strip(" │"))[0])
    assert 50 < rate < 150, gyro  # simulated at 100 Hz
    assert re.search(r"x=-?\d+\.\d+±\d+\.\d+", text), text  # the estimate with its 1σ

    def estimates(t: str) -> int:
        row = next(ln for ln in t.splitlines() if re.match(r"^\W*ekf\W+Estimate", ln))
        return int(row.split()[-4])

    n0 = estimates(text)
    tmux.wait_for(lambda t: estimates(t) > n0 + 10, 20, "more estimates counted (live update)")
    tmux("send-keys", "-t", "t", "q")
    tmux.wait_for(lambda t: "TOP-EXIT=0" in t, 15, "vind top exiting with 0 on q")
    assert "Traceback" not in tmux.pane()


def test_top_quits_cleanly_on_ctrl_c(live: str, tmux: Tmux) -> None:
    _start_top(tmux, live)
    tmux.wait_for(lambda t: "Estimate" in t, 60, "the estimate topic")
    tmux("send-keys", "-t", "t", "C-c")
    text = tmux.wait_for(lambda t: "TOP-EXIT=" in t, 15, "vind top exiting on Ctrl-C")
    assert "TOP-EXIT=0" in text and "Traceback" not in text


def test_top_into_a_pipe_prints_a_snapshot_every_interval(live: str) -> None:
    # not a terminal: a live redraw would print nothing until it ends; a killed tool, never
    proc = subprocess.Popen(
        [sys.executable, "-m", "vind", "top", "--directory", live, "--interval-s", "0.5"],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "COLUMNS": "150"},
    )
    try:
        time.sleep(4.0)
    finally:
        proc.terminate()
        out, err = proc.communicate(timeout=15)
    assert proc.returncode in (0, -15), err
    assert out.count("vind top · directory " + live) >= 3, out
    assert "xsens/gyro" in out and "Traceback" not in err
