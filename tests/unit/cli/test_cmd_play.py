"""``vind play``: option values and inputs that are not a Vind recording, each one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.cli.main import main


@pytest.mark.parametrize(
    ("option", "value"),
    [("--rate", "inf"), ("--rate", "nan"), ("--start-s", "nan"), ("--wait-s", "inf")],
)
def test_non_finite_numbers_are_usage_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], option: str, value: str
) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["play", str(tmp_path / "x.mcap"), option, value])
    assert exc.value.code == 2
    assert f"{option}: expected a finite number, got '{value}'" in capsys.readouterr().err


@pytest.mark.parametrize("command", ["play", "info"])
def test_a_folder_is_named_a_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str
) -> None:
    folder = tmp_path / "adir"
    folder.mkdir()
    assert main([command, str(folder)]) == 1
    assert capsys.readouterr().err == (
        f"vind: error: {folder}: is a directory; expected a Vind .mcap recording\n"
    )
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n", encoding="utf-8")
    assert main([command, str(folder)]) == 1
    assert capsys.readouterr().err == (
        f"vind: error: {folder}: a ROS 2 bag folder, not a Vind recording; "
        f"`vind convert {folder} run.mcap` makes one of it\n"
    )
