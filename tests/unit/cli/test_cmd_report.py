"""``vind report``: option values checked at parse time (usage errors, exit 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

import vind.cli.main as main_module


@pytest.mark.parametrize("value", ["nan", "inf"])
def test_a_non_finite_reference_offset_is_a_usage_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], value: str
) -> None:
    with pytest.raises(SystemExit) as exc:
        main_module.main(["report", str(tmp_path), "--reference-time-offset-s", value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"--reference-time-offset-s: expected a finite number, got '{value}'" in err


def test_a_recording_without_its_configuration_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # it is read only to re-run the filter, which needs the configuration: never ignored
    assert main_module.main(["report", str(tmp_path), "--recording", "run.mcap"]) == 1
    assert "--recording goes with --config CONFIG" in capsys.readouterr().err
