"""``vind replay`` around its output folder and its ``--rate``: a file in the way refused before
the replay, an earlier replay's files of filters not in this run removed (and nothing else),
non-finite rates refused by the parser (exit code 2)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from vind.apps.demo import config_dir, to_recording
from vind.cli.main import main
from vind.interop.matlab import write_mat
from vind.sim import pioneer_paper_scenario, simulate

#: Two filters, ekf and kf, over the simulated Pioneer's sensors.
CONFIG = config_dir() / "kf_hexamite_optitrack.yaml"


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "pioneer.mat"
    write_mat(path, to_recording(simulate(pioneer_paper_scenario(duration_s=4.0), seed=0)))
    return path


def replay(
    capsys: pytest.CaptureFixture[str], recording: Path, out: Path, *argv: str
) -> tuple[int, str, str]:
    code = main(["replay", str(CONFIG), str(recording), "-o", str(out), *argv])
    stdout, stderr = capsys.readouterr()
    return code, stdout, stderr


def test_a_file_as_output_is_refused_before_the_replay(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "afile"
    out.write_text("kept")
    code, stdout, stderr = replay(capsys, recording, out)
    assert (code, stdout) == (1, "")
    assert stderr == f"vind: error: {out}: is a file; --output names a folder\n"
    assert out.read_text() == "kept"


def test_an_earlier_replays_filters_not_in_this_run_are_removed(
    recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    assert replay(capsys, recording, out, "-q")[0] == 0
    assert {"ekf.tum", "kf.tum", "kf_state.csv"} <= {p.name for p in out.iterdir()}
    (out / "notes.txt").write_text("mine")  # the user's: never Vind's to remove
    (out / "report.html").write_text("vind report's")
    code, stdout, _ = replay(capsys, recording, out, "--filter", "ekf")
    assert code == 0
    assert stdout.splitlines()[0] == (
        "removed kf.tum, kf_state.csv: filters of an earlier replay into this folder that this "
        "run did not write"
    )
    assert sorted(p.name for p in out.iterdir()) == [
        "ekf.tum", "ekf_state.csv", "notes.txt", "report.html", "summary.json", "summary.txt"
    ]  # fmt: skip
    assert list(json.loads((out / "summary.json").read_text())) == ["source", "duration_s", "ekf"]
    # the same filters again: nothing stale, nothing said
    code, stdout, _ = replay(capsys, recording, out, "--filter", "ekf")
    assert code == 0 and "removed" not in stdout


@pytest.mark.parametrize("rate", ["inf", "nan", "0"])
def test_a_rate_that_is_not_finite_and_positive_is_a_usage_error(
    rate: str, recording: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["replay", str(CONFIG), str(recording), "-o", str(tmp_path / "o"), "--rate", rate])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    want = "a positive number" if rate == "0" else "a finite number"
    assert f"argument --rate: expected {want}, got {rate!r}" in err
    assert not (tmp_path / "o").exists()
