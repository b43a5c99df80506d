"""``vind graph [--dot FILE]`` against a live in-process system over tcp loopback."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.procs import LiveSystem
from vind.cli.main import main


@pytest.fixture(scope="module")
def live() -> Iterator[LiveSystem]:
    with LiveSystem(rate_hz=50.0) as system:
        yield system


def test_graph_text_and_dot_file(
    live: LiveSystem, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    dot = tmp_path / "system.dot"
    assert main(["graph", "--dot", str(dot), "--directory", live.endpoint]) == 0
    out, err = capsys.readouterr()
    assert "plain mode" in err
    assert out.splitlines() == [
        "(no publisher) -> imu0 [?] -> ekf",
        "cam -> pose [vind.v1.Pose2D] -> ekf",
    ]
    text = dot.read_text()
    assert text.startswith("digraph vind {\n") and text.endswith("}\n")
    assert '"n:cam" -> "t:pose";' in text and '"t:pose" -> "n:ekf";' in text
    assert '"t:imu0" -> "n:ekf";' in text
    assert "/vind/status" not in text


def test_graph_dot_to_stdout_with_status(
    live: LiveSystem, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["graph", "--dot", "-", "--all", "--directory", live.endpoint]) == 0
    out = capsys.readouterr().out
    assert out.startswith("digraph vind {")
    assert '"n:cam" -> "t:/vind/status";' in out and '"n:ekf" -> "t:/vind/status";' in out


def test_graph_unwritable_dot_file(
    live: LiveSystem, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "missing" / "g.dot"
    assert main(["graph", "--dot", str(target), "--directory", live.endpoint]) == 1
    assert capsys.readouterr().err.splitlines()[-1].startswith(f"vind: error: --dot {target}:")
