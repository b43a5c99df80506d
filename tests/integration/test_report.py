"""vind report on a replay of the TU Chemnitz Labyrinth (real UWB ranges + odometry, with
ground truth): the page loads in headless Chromium with no console errors and every figure
rendered; the NIS series are the core's own (their mean is the replay's mean NIS)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import vind.cli.main as cli
from vind.interop import open_recording
from vind.interop.tum import write_tum

ROOT = Path(__file__).resolve().parents[2]
CONFIG = ROOT / "examples" / "range_beacons" / "labyrinth_ekf.yaml"
CHROMIUM = shutil.which("chromium")

pytestmark = pytest.mark.integration


def _chromium(url: str, profile: Path) -> tuple[str, str]:
    r = subprocess.run(
        [
            str(CHROMIUM),
            "--headless",
            "--no-sandbox",  # root in CI
            "--disable-gpu",
            "--enable-logging=stderr",
            "--v=0",
            f"--user-data-dir={profile}",
            "--dump-dom",
            url,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    return r.stdout, r.stderr


@pytest.mark.skipif(CHROMIUM is None, reason="needs chromium (Debian package chromium)")
def test_the_report_loads_in_chromium_with_every_figure(shared_data: Path, tmp_path: Path) -> None:
    recording = shared_data / "range_beacons" / "labyrinth_tuc"
    out = tmp_path / "out"
    assert cli.main(["replay", str(CONFIG), str(recording), "-o", str(out), "-q"]) == 0
    truth = open_recording(recording).stream("Indoor_UWB#truth")
    ref = tmp_path / "truth.tum"
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(truth), 1))
    write_tum(ref, truth.stamps_ns, np.column_stack([truth.values[:, :2], np.zeros(len(truth))]), q)
    assert cli.main(["report", str(out), "-r", str(ref), "--config", str(CONFIG)]) == 0
    page = out / "report.html"
    pngs = {"timing.png", "ekf_trajectory.png", "ekf_errors.png", "ekf_ellipses.png", "ekf_nis.png"}
    assert pngs <= {p.name for p in out.glob("*.png")}
    for name in pngs:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    # a page with a console error is seen as one: the check below can fail
    bad = tmp_path / "bad.html"
    bad.write_text("<html><body><script>undefinedFn();</script></body></html>")
    _dom, err = _chromium(bad.as_uri(), tmp_path / "profile-bad")
    assert "CONSOLE" in err and "undefinedFn" in err

    dom, err = _chromium(page.as_uri(), tmp_path / "profile")
    console = [ln for ln in err.splitlines() if ":CONSOLE" in ln]
    assert console == [], console
    assert 'data-rendered="5/5"' in dom  # the page's own count of images decoded
    assert dom.count('data-rendered="yes"') == 5 and 'data-rendered="no"' not in dom
    assert "Sensor timing" in dom and "Filter ekf" in dom

    # the NIS per update is the core's: its mean per stream is the replay's mean NIS
    from vind.apps.report import nis_series
    from vind.config import load_config

    series = nis_series(load_config(CONFIG), open_recording(recording), "ekf")
    summary = json.loads((out / "summary.json").read_text())
    assert series, "no NIS series"
    for stream, s in series.items():
        assert np.mean(s.nis) == pytest.approx(summary["ekf"]["streams"][stream]["mean_nis"])


@pytest.mark.parametrize(
    ("config", "recording", "references"),
    [
        (
            CONFIG,
            "range_beacons/labyrinth_tuc",
            ["range_beacons/labyrinth_tuc/Indoor_UWB_GT.txt", "range_beacons/labyrinth_tuc"],
        ),
        (
            ROOT / "examples" / "range_beacons" / "plaza1_ekf.yaml",
            "range_beacons/plaza_cmu/Plaza1_.mat",
            ["range_beacons/plaza_cmu/Plaza1_.mat"],
        ),
    ],
    ids=["labyrinth", "plaza1"],
)
def test_the_report_takes_the_references_vind_evaluate_reads(
    shared_data: Path, tmp_path: Path, config: Path, recording: str, references: list[str]
) -> None:
    out = tmp_path / "out"
    assert (
        cli.main(["replay", str(config), str(shared_data / recording), "-o", str(out), "-q"]) == 0
    )
    for ref in references:
        assert cli.main(["report", str(out), "-r", str(shared_data / ref)]) == 0
        page = (out / "report.html").read_text(encoding="utf-8")
        # the data set's ground truth overlaps the estimate: a real error figure, no note
        assert "inside the band: x: " in page and 'class="note">errors' not in page


def test_euroc_nis_is_the_replays_and_the_errors_have_the_imu3d_axes(
    shared_data: Path, tmp_path: Path
) -> None:
    config = ROOT / "examples" / "euroc" / "imu_vicon_ekf.yaml"
    out = tmp_path / "out"
    data = shared_data / "euroc_v2_03"
    assert cli.main(["replay", str(config), str(data), "-o", str(out), "-q"]) == 0
    args = ["report", str(out), "-r", str(data / "vicon0"), "--config", str(config)]
    assert cli.main([*args, "--extrinsic", f"{config}:vicon0"]) == 0
    page = (out / "report.html").read_text(encoding="utf-8")
    # the Vicon marker's track implied by the estimate, on the body's clock: inside ±3σ
    assert "inside the band: x: 100 %, y: 100 %, z: 100 %." in page
    assert (out / "ekf_ellipses.png").is_file()
    # vicon0 has time_offset_s +0.2 s: fed in the core's order its NIS is the replay's
    from vind.apps.report import nis_series
    from vind.config import load_config

    stats = json.loads((out / "summary.json").read_text())["ekf"]["streams"]["vicon0"]
    s = nis_series(load_config(config), open_recording(data), "ekf")["vicon0"]
    assert len(s.nis) == stats["applied"] + stats["gated"]
    assert np.mean(s.nis) == pytest.approx(stats["mean_nis"], rel=1e-9)
    assert set(s.dof) == {6}


def test_the_nis_dof_are_the_components_the_masks_let_through(shared_data: Path) -> None:
    from vind.apps.report import nis_series
    from vind.config import load_config

    config = ROOT / "examples" / "robot_localization" / "bag1_ekf.yaml"
    bag = shared_data / "robot_localization" / "test1_husky_gps_imu_odom.bag"
    series = nis_series(load_config(config), open_recording(bag), "husky")
    # odom mask [vx, vy, vz]; imu [roll_rate, pitch_rate | ax, ay, az]; orientation [r, p, y]
    dof = {name: set(s.dof) for name, s in series.items()}
    assert dof == {"odom": {3}, "imu/gyro": {2}, "imu/accel": {3}, "imu_orientation": {3}}
