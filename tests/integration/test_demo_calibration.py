"""``vind demo --calibration``: the paper's calibration experiment on the simulated Pioneer
finds the OptiTrack's and the Hexamite's mountings and delays, writes the result and the report
with the raw-against-calibrated figure, and reports the solve time."""

from __future__ import annotations

from pathlib import Path

import pytest

import vind.cli.main as cli

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("calibration")]


def test_demo_calibration_finds_the_mountings(tmp_path: Path) -> None:
    from vind.apps.calibration_demo import run_calibration_demo

    res = run_calibration_demo(15.0, 1, tmp_path, figure=False)
    by = {s.name: s for s in res.sensors}
    opti, hexa = by["optitrack"], by["hexamite"]
    # 120 Hz mocap at 1 mm: sub-millisecond delay, lever arm within a centimetre or two
    # (the slow Pioneer barely turns), rotation within a degree
    assert opti.delay_error_ms < 3.0 and max(opti.lever_error_mm) < 25.0
    assert opti.rotation_error_deg < 1.0
    # the heights are given (known_translation: [z]) and stay where they were put
    assert opti.lever_error_mm[2] < 1e-3 and hexa.lever_error_mm[2] < 1e-3
    # the 10 Hz ultrasound: a delay within 20 ms of the true 30, the emitter within 3 cm
    assert hexa.delay_error_ms < 20.0 and max(hexa.lever_error_mm) < 30.0
    # the errors are of the size of the reported σ (within 4σ)
    for s in (opti, hexa):
        assert s.delay_error_ms < 4 * s.delay_std_ms + 0.05
    assert res.solve_time_s > 0.0  # measured, not bounded (benchmarks/README.md)
    assert (tmp_path / "result.yaml").exists() and not (tmp_path / "report").exists()


def test_demo_calibration_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["demo", "--calibration", "--duration-s", "5"]) == 1
    assert "--duration-s: expected at least 10 s, got 5.0" in capsys.readouterr().err
    code = cli.main(["demo", "--calibration", "--duration-s", "12", "-o", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert "| optitrack |" in out and "| hexamite |" in out
    assert "solve time" in out and "the design: 120 s" in out
    assert (tmp_path / "result.yaml").exists()
    # the report's raw_vs_calibrated.png is the paper's Figure 4
    assert (tmp_path / "report" / "raw_vs_calibrated.png").stat().st_size > 50_000
