"""``vind record`` as a user runs it, against a live in-process system over tcp loopback (a real
directory; ``cam`` publishes ``pose``; ``ekf`` subscribes to ``imu0``, which nobody publishes):
an existing output refused unless ``--force``, ``--quiet``'s one line, the counts' grammar, and
named topics that no publisher serves."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.support.procs import LiveSystem
from vind.cli.main import main

pytest.importorskip("mcap", reason="the 'record' extra (mcap) is not installed")

PLAIN = (
    "vind: plain mode (no CURVE keys: --keys-dir or $VIND_KEYS_DIR): traffic is neither "
    "encrypted nor authenticated"
)


@pytest.fixture(scope="module")
def live() -> Iterator[LiveSystem]:
    with LiveSystem(rate_hz=200.0) as system:
        yield system


def record(
    capsys: pytest.CaptureFixture[str], live: LiveSystem, out: Path, *argv: str
) -> tuple[int, str, str]:
    code = main(["record", *argv, "-o", str(out), "--directory", live.endpoint])
    stdout, stderr = capsys.readouterr()
    return code, stdout, stderr


def test_an_existing_output_is_refused_before_anything_starts(
    live: LiveSystem, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run.mcap"
    out.write_bytes(b"the first recording")
    code, stdout, stderr = record(capsys, live, out, "pose", "--duration-s", "0.5", "--quiet")
    assert code == 1 and stdout == ""
    # one line, and no plain-mode notice: the directory was not even asked
    assert stderr.splitlines() == [
        f"vind: error: {out}: exists; remove it, name another output or give --force to "
        "overwrite it"
    ]
    assert out.read_bytes() == b"the first recording"


def test_force_overwrites(
    live: LiveSystem, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from vind.interop.mcap_file import recording_info

    out = tmp_path / "run.mcap"
    out.write_bytes(b"the first recording")
    code, stdout, _ = record(capsys, live, out, "pose", "-n", "5", "--duration-s", "10", "--force")
    assert code == 0 and "wrote 5 messages" in stdout
    assert recording_info(out).messages == 5


def test_the_help_names_force(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["record", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "--force overwrite the output if it exists already" in text
    assert "an existing file is refused unless --force" in text


def test_quiet_prints_only_the_summary_line(
    live: LiveSystem, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "quiet.mcap"
    code, stdout, stderr = record(capsys, live, out, "pose", "--duration-s", "0.5", "--quiet")
    assert code == 0
    (line,) = stdout.splitlines()
    assert re.fullmatch(rf"wrote \d+ messages on 1 topic to {re.escape(str(out))} in 0\.\d s", line)
    assert stderr.splitlines() == [PLAIN]  # no banner; warnings and errors would be here


def test_counts_of_one_are_singular(
    live: LiveSystem, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "one.mcap"
    code, stdout, stderr = record(capsys, live, out, "pose", "-n", "1", "--duration-s", "10")
    assert code == 0
    lines = stdout.splitlines()
    assert lines[0].split() == ["topic", "written", "dropped", "lost", "publishers"]
    row = lines[1].split()
    # what arrived past the limit was never to be written: not dropped, no "fell behind"
    assert row == ["pose", "1", "0", "0", "cam"]
    assert "behind" not in stderr
    assert lines[-1].startswith(f"wrote 1 message on 1 topic to {out} in ")


def test_a_topic_without_a_publisher_is_said_once_and_summarised(
    live: LiveSystem, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "typo.mcap"
    # longer than the recorder's wait (2 s): said while recording
    code, stdout, stderr = record(capsys, live, out, "pose", "nosuchtopic", "--duration-s", "2.5")
    assert code == 0  # the rest was recorded: not a failure
    warning = "vind: warning: nosuchtopic: no publisher seen; nothing recorded from it"
    assert stderr.splitlines().count(warning) == 1
    assert "pose: no publisher" not in stderr
    rows = {ln.split()[0]: ln.split() for ln in stdout.splitlines()[1:-1]}
    assert rows["nosuchtopic"] == ["nosuchtopic", "0", "0", "0", "none", "seen"]
    assert rows["pose"][-1] == "cam"
    assert stdout.splitlines()[-1].endswith(" s; no publisher seen on nosuchtopic")
    # and vind info says it of the file
    assert main(["info", str(out)]) == 0
    info = capsys.readouterr().out
    assert "  no publisher seen on nosuchtopic: nothing recorded from it" in info.splitlines()


def test_a_short_recording_says_it_at_the_end(
    live: LiveSystem, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "short.mcap"
    code, stdout, stderr = record(
        capsys, live, out, "imu0", "nosuchtopic", "--duration-s", "0.5", "--quiet"
    )
    assert code == 0
    assert stderr.splitlines() == [
        PLAIN,
        "vind: warning: imu0: no publisher seen; nothing recorded from it",
        "vind: warning: nosuchtopic: no publisher seen; nothing recorded from it",
    ]
    (line,) = stdout.splitlines()
    assert line == (
        f"wrote 0 messages on 0 topics to {out} in 0.5 s; no publisher seen on imu0, nosuchtopic"
    )
