"""vind.apps.report: the NIS the page shows is the replay's, with the degrees of freedom the
core fused; references read as vind evaluate reads them; the error figure takes the motion
model's position states from the layout table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vind.apps.demo import config_dir, to_recording
from vind.apps.replay import replay, write_outputs
from vind.apps.report import nis_series, write_report
from vind.config import load_config
from vind.errors import ConfigError, InteropError
from vind.interop.tum import write_tum
from vind.sim import pioneer_paper_scenario, simulate
from vind.tools import read_state_csv

# the motion capture as a 2D pose of which the filter may use x and y only (2 degrees of
# freedom of the 3 the message has), on a clock 50 ms behind the body's: fed by its raw stamps
# it would arrive ahead of the IMU readings it is predicted with
MASKED_LATE_MOCAP = """\
extends: {base}
system: {{name: masked-late-mocap}}
topology:
  sensors:
    xsens: {{consumers: {{ekf: input}}}}
    optitrack: {{message: Pose2D, consumers: {{ekf: measurement}}}}
parameters:
  sensors:
    optitrack:
      mask: [x, y]
      time_offset_s: 0.05
      noise: {{std: [0.01, 0.01, 0.02]}}
"""


@pytest.fixture(scope="module")
def replayed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Any, Any]:
    """(replay output folder, configuration, recording) of 8 s of the simulated experiment."""
    tmp = tmp_path_factory.mktemp("report")
    path = tmp / "masked_late_mocap.yaml"
    path.write_text(MASKED_LATE_MOCAP.format(base=config_dir() / "base.yaml"), encoding="utf-8")
    config = load_config(path)
    recording = to_recording(simulate(pioneer_paper_scenario(duration_s=8.0), seed=0))
    out = tmp / "out"
    write_outputs(replay(config, recording), out)
    return out, config, recording


def test_the_nis_is_the_replays_with_the_dof_the_mask_leaves(
    replayed: tuple[Path, Any, Any],
) -> None:
    out, config, recording = replayed
    stats = json.loads((out / "summary.json").read_text())["ekf"]["streams"]["optitrack"]
    s = nis_series(config, recording, "ekf")["optitrack"]
    # every update the replay counted, each with the NIS the replay summed
    assert len(s.nis) == stats["applied"] + stats["gated"] > 500
    assert np.mean(s.nis) == pytest.approx(stats["mean_nis"], rel=1e-12)
    # the configured mask [x, y] of a message with x, y, yaw: 2 components fused, not 3
    assert set(s.dof) == {2}
    # the stamps are the filter's clock (the sensor's + its offset)
    assert s.stamps_ns[0] >= int(recording.streams["optitrack#pose"].stamps_ns[0]) + 50_000_000


def _imu3d_output(tmp: Path, n: int = 50) -> tuple[Path, Path]:
    """A replay output folder of an imu3d filter (state columns px, py, pz) that is 1 cm off
    in x from a straight-line reference, with σ 1 cm (3σ holds the error)."""
    out = tmp / "out"
    out.mkdir()
    t_ns = 1_000_000_000 + np.arange(n, dtype=np.int64) * 100_000_000
    ref_p = np.column_stack([np.linspace(0, 5, n), np.zeros(n), np.ones(n)])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    est_p = ref_p + np.array([0.01, 0.0, 0.0])
    write_tum(out / "ekf.tum", t_ns, est_p, q)
    states = ["px", "py", "pz", "vx", "vy", "vz", "qw", "qx", "qy", "qz"]
    states += ["b_ax", "b_ay", "b_az", "b_gx", "b_gy", "b_gz"]
    errors = ["px", "py", "pz", "vx", "vy", "vz", "rx", "ry", "rz"]
    errors += ["b_ax", "b_ay", "b_az", "b_gx", "b_gy", "b_gz"]
    x = np.zeros((n, len(states)))
    x[:, :3] = est_p
    x[:, 6] = 1.0
    header = ",".join(["t_s", *states, *(f"sigma_{c}" for c in errors)])
    rows = np.column_stack([t_ns * 1e-9, x, np.full((n, len(errors)), 0.01)])
    np.savetxt(out / "ekf_state.csv", rows, delimiter=",", header=header, comments="")
    summary = {
        "source": str(tmp / "nowhere"),
        "duration_s": (n - 1) * 0.1,
        "ekf": {"motion_model": "imu3d", "estimates": n, "streams": {}},
    }
    (out / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    ref = tmp / "reference.tum"
    write_tum(ref, t_ns, ref_p, q)
    return out, ref


def test_the_error_figure_of_an_imu3d_filter_has_its_three_axes(tmp_path: Path) -> None:
    out, ref = _imu3d_output(tmp_path)
    page = write_report(out, reference=ref).read_text(encoding="utf-8")
    assert (out / "ekf_errors.png").is_file() and (out / "ekf_ellipses.png").is_file()
    assert "inside the band: x: 100 %, y: 100 %, z: 100 %." in page
    from vind.apps.report import position_states

    table = read_state_csv(out / "ekf_state.csv")
    assert position_states("imu3d", table) == ("px", "py", "pz")


def test_a_model_with_no_position_column_says_so_instead_of_an_empty_figure(
    tmp_path: Path,
) -> None:
    out, ref = _imu3d_output(tmp_path)
    csv = out / "ekf_state.csv"
    lines = csv.read_text(encoding="utf-8").splitlines()
    lines[0] = lines[0].replace("sigma_px", "sigma_ex").replace("sigma_py", "sigma_ey")
    csv.write_text("\n".join(lines) + "\n", encoding="utf-8")
    page = write_report(out, reference=ref).read_text(encoding="utf-8")
    assert "ekf_state.csv has no position standard deviations" in page
    assert "inside the band: ." not in page


def test_a_labyrinth_ground_truth_text_is_a_reference(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out, _ = _imu3d_output(tmp_path)
    gt = tmp_path / "Indoor_UWB_GT.txt"
    t = 1.0 + np.arange(50) * 0.1
    gt.write_text(
        "".join(f"point2 {ti:.3f} {5 * i / 49:.6f} 0.0 1e-4 0 0 1e-4\n" for i, ti in enumerate(t)),
        encoding="utf-8",
    )
    from vind.tools import plot

    seen: list[str] = []
    drawn = plot.plot_trajectories

    def spy(trajectories: Any, reference: Any = None, **kw: Any) -> Any:
        seen.append(reference.name)
        return drawn(trajectories, reference, **kw)

    monkeypatch.setattr(plot, "plot_trajectories", spy)
    page = write_report(out, reference=gt).read_text(encoding="utf-8")
    # the legend's "reference (NAME)" names the file, not "reference (reference)"
    assert seen == ["Indoor_UWB_GT"]
    assert "inside the band: x: 100 %, y: 100 %" in page


def test_a_reference_that_does_not_overlap_in_time_is_a_clear_note(tmp_path: Path) -> None:
    out, ref = _imu3d_output(tmp_path)
    late = tmp_path / "late.tum"
    lines = ref.read_text(encoding="utf-8").splitlines()
    late.write_text(
        "".join(f"{float(ln.split()[0]) + 1000:.9f} {' '.join(ln.split()[1:])}\n" for ln in lines),
        encoding="utf-8",
    )
    page = write_report(out, reference=late).read_text(encoding="utf-8")
    assert "do not overlap in time" in page


def test_a_missing_reference_is_an_error(tmp_path: Path) -> None:
    out, _ = _imu3d_output(tmp_path)
    with pytest.raises(InteropError, match="no such file"):
        write_report(out, reference=tmp_path / "absent.tum")


@pytest.mark.parametrize(
    ("content", "why"),
    [
        (b"{bad", "not JSON"),
        (b"", "not JSON \\(empty file\\)"),
        (b"\xff\xfe\x00\x81garbage", "not UTF-8"),
        (b"[1, 2]", "got an array"),
        (b'{"ekf": {"motion_model": "imu3d", "streams": [1]}}', "ekf.streams"),
    ],
)
def test_a_damaged_summary_is_an_error_naming_the_file(
    tmp_path: Path, content: bytes, why: str
) -> None:
    out, _ = _imu3d_output(tmp_path)
    (out / "summary.json").write_bytes(content)
    with pytest.raises(ConfigError, match=f"summary.json: .*{why}") as info:
        write_report(out)
    assert "expected the JSON object `vind replay ... --output` writes" in str(info.value)


def test_a_configuration_without_the_runs_filter_is_an_error_before_the_recording(
    tmp_path: Path,
) -> None:
    out, _ = _imu3d_output(tmp_path)
    # its filter is "jackal", the run's "ekf"; the summary's source does not exist, so a
    # configuration that got past the check would fail on the recording instead
    other = Path(__file__).parents[3] / "examples/robot_localization/bag2_ukf.yaml"
    with pytest.raises(
        ConfigError, match="no filter named 'ekf'.* ran ekf, the configuration has jackal"
    ):
        write_report(out, config=other)
