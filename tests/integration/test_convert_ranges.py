"""A range data set converted to a Vind recording replays as the data set itself: the ranges
and the beacons' surveyed positions (in the plane, as the Labyrinth's are) go through."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.cli.main import main

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.integration
def test_the_labyrinth_through_a_vind_recording_replays_to_the_bit(
    shared_data: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    data = shared_data / "range_beacons" / "labyrinth_tuc"
    config = ROOT / "examples" / "range_beacons" / "labyrinth_ekf.yaml"
    mcap = tmp_path / "labyrinth.mcap"
    assert main(["convert", str(data), str(mcap)]) == 0
    out = capsys.readouterr().out
    assert "left out" not in out and "Indoor_UWB        vind.v1.Range    233" in out
    assert main(["replay", str(config), str(data), "-o", str(tmp_path / "direct")]) == 0
    assert main(["replay", str(config), str(mcap), "-o", str(tmp_path / "mcap")]) == 0
    direct = (tmp_path / "direct" / "ekf_state.csv").read_bytes()
    assert (tmp_path / "mcap" / "ekf_state.csv").read_bytes() == direct
