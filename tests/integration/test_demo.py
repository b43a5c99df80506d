"""The paper's experiment on the simulated Pioneer: the error table makes physical sense."""

from __future__ import annotations

from pathlib import Path

import pytest

import vind.cli.main as cli
from vind.apps.demo import run_paper_experiment


@pytest.mark.slow
def test_error_ordering_and_outputs(tmp_path: Path) -> None:
    res = run_paper_experiment(
        duration_s=90.0,
        seed=3,
        output_dir=tmp_path,
        combinations=["xsens_optitrack", "xsens_hexamite", "xsens_both"],
    )
    mse = {r.config: r.mse_m2 for r in res.results}
    # centimetre ultrasound beats 0.5 m-noisy mocap (even across its 5 s outage); both together
    # beat either alone. (On runs shorter than ~90 s the outage's share makes this seed-dependent
    # with the paper's tuning, which over-states the Hexamite's noise 44-fold.)
    assert mse["xsens_both"] < mse["xsens_hexamite"] < mse["xsens_optitrack"]
    # and every combination tracks the path to well under the mocap noise
    assert all(r.rmse_m < 0.2 for r in res.results)
    # the mocap observes heading; the Hexamite's positions alone, under the paper's tuning, do not
    # hold it (the table reports it, the paper does not)
    heading = {r.config: r.heading_rmse_rad for r in res.results}
    assert heading["xsens_optitrack"] < 0.02 and heading["xsens_both"] < 0.02
    assert "heading RMSE [°]" in res.table()
    assert res.figure is not None and res.figure.stat().st_size > 20_000
    assert (tmp_path / "xsens_both" / "ekf.tum").exists()
    assert "XSens" in res.table()


def test_cli_rejects_too_short_a_run(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["demo", "--duration-s", "1"]) == 1
    assert "vind: error: --duration-s: expected at least 10 s, got 1.0" in capsys.readouterr().err


def test_workers_do_not_change_the_results() -> None:
    combos = ["xsens_hexamite", "arduimu_both"]
    one = run_paper_experiment(duration_s=12.0, seed=5, combinations=combos, workers=1)
    two = run_paper_experiment(duration_s=12.0, seed=5, combinations=combos, workers=2)
    assert [r.mse_m2 for r in one.results] == [r.mse_m2 for r in two.results]
