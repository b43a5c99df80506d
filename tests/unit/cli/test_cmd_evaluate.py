"""``vind evaluate``: reports, JSON, and one-line errors with exit code 1."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import vind.cli.main as main_module
from vind.geometry import matrix_from_rotvec, quat_from_euler_zyx, quat_from_matrix, quat_multiply
from vind.interop.tum import write_tum

R = matrix_from_rotvec([0.1, -0.2, 0.8])
T = np.array([1.0, -2.0, 0.5])


@pytest.fixture(autouse=True)
def _evaluate_registered(monkeypatch: pytest.MonkeyPatch) -> None:
    """Registers ``evaluate`` in case ``vind.cli.main`` does not list it (yet)."""
    if "evaluate" not in main_module.SUBCOMMAND_MODULES:
        monkeypatch.setattr(
            main_module, "SUBCOMMAND_MODULES", (*main_module.SUBCOMMAND_MODULES, "evaluate")
        )


def _reference(n: int = 400) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    k = np.arange(n)
    stamps = 1_500_000_000 * 10**9 + k * 20_000_000  # 50 Hz, epoch stamps
    t = k * 0.01
    pos = np.column_stack([3 * np.cos(t), 2 * np.sin(t), 0.3 * np.sin(3 * t)])
    q = quat_from_euler_zyx(t, 0.1 * np.sin(t), 0.1 * np.cos(2 * t))
    return stamps, pos, q


def write_pair(folder: Path, noise: float = 0.0) -> tuple[Path, Path]:
    """ref.tum and est.tum with ref = R est + T (+ noise)."""
    folder.mkdir(parents=True, exist_ok=True)
    stamps, pos, q = _reference()
    write_tum(folder / "ref.tum", stamps, pos, q)
    rng = np.random.default_rng(0)
    est_p = (pos - T) @ R + rng.normal(0.0, noise, pos.shape)
    est_q = quat_multiply(quat_from_matrix(R.T), q)
    write_tum(folder / "est.tum", stamps, est_p, est_q)
    return folder / "est.tum", folder / "ref.tum"


def test_evaluate_recovers_a_known_transform(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    est, ref = write_pair(tmp_path)
    out_json = tmp_path / "out.json"
    code = main_module.main(
        ["evaluate", str(est), "--reference", str(ref), "--json", str(out_json)]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"reference: ref ({ref}, 400 poses, 8.0 s)\n")
    assert "est: 400 of 400 poses paired (interpolate, max dt 0.05 s); se3 alignment" in out
    for label in ("ATE      rmse", "ATE rot  rmse", "RPE 1 m  translation rmse", "MSE", "heading"):
        assert label in out
    assert f"wrote {out_json}" in out
    doc = json.loads(out_json.read_text(encoding="utf-8"))
    (entry,) = doc["estimates"]
    assert entry["name"] == "est" and entry["file"] == str(est)
    assert entry["ate_m"]["rmse"] < 1e-6
    np.testing.assert_allclose(entry["alignment"]["rotation"], R, atol=1e-6)
    np.testing.assert_allclose(entry["alignment"]["translation_m"], T, atol=1e-6)
    assert entry["nees_position"] is None
    assert doc["reference"] == {"file": str(ref), "name": "ref", "poses": 400}


def test_evaluate_options_reach_the_metrics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    est, ref = write_pair(tmp_path, noise=0.01)
    out_json = tmp_path / "o.json"
    args = ["evaluate", str(est), "-r", str(ref), "--align", "none", "--association", "nearest"]
    args += ["--rpe-delta", "100", "--rpe-unit", "s", "--json", str(out_json)]
    assert main_module.main(args) == 0
    out = capsys.readouterr().out
    assert "(nearest, max dt 0.05 s)\n" in out  # no alignment clause
    assert "RPE 100 s  translation rmse nan m" in out
    entry = json.loads(out_json.read_text(encoding="utf-8"))["estimates"][0]
    assert entry["ate_m"]["rmse"] > 1.0  # not aligned
    assert entry["rpe"]["translation_m"]["rmse"] is None  # NaN → null: valid JSON
    assert entry["association"]["method"] == "nearest"


def test_evaluate_a_replay_folder_with_state_csv_against_an_asl_csv(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    stamps, pos, q = _reference()
    gt = tmp_path / "vicon0" / "data.csv"
    gt.parent.mkdir()
    rows = [f"{s},{p[0]!r},{p[1]!r},{p[2]!r},{w!r},{x!r},{y!r},{z!r}" for s, p, (w, x, y, z) in
            zip(stamps.tolist(), pos.tolist(), q.tolist(), strict=True)]  # fmt: skip
    header = "#timestamp [ns],p_RS_R_x [m],p_RS_R_y [m],p_RS_R_z [m],q_RS_w [],q_RS_x [],"
    gt.write_text(header + "q_RS_y [],q_RS_z []\n" + "\n".join(rows) + "\n", encoding="utf-8")
    run = tmp_path / "run"
    run.mkdir()
    rng = np.random.default_rng(4)
    sigma = 0.05
    noisy = pos + rng.normal(0.0, sigma, pos.shape)
    write_tum(run / "ekf.tum", stamps, noisy, q)
    write_tum(run / "odom.tum", stamps, pos * 1.1, q)
    lines = ["t_s,x,y,yaw,sigma_x,sigma_y,sigma_yaw"]
    lines += [f"{s * 1e-9:.9g},{p[0]},{p[1]},0,{sigma},{sigma},0.1" for s, p in
              zip(stamps.tolist(), noisy.tolist(), strict=True)]  # fmt: skip
    (run / "ekf_state.csv").write_text("\n".join(lines) + "\n", encoding="utf-8")
    out_json = tmp_path / "r.json"
    code = main_module.main(
        ["evaluate", str(run), "-r", str(gt.parent), "--align", "none", "--json", str(out_json)]
    )
    assert code == 0
    out = capsys.readouterr().out
    assert "reference: vicon0" in out
    assert "ekf: 400 of 400" in out and "odom: 400 of 400" in out
    assert out.count("NEES") == 1
    entries = json.loads(out_json.read_text(encoding="utf-8"))["estimates"]
    assert [e["name"] for e in entries] == ["ekf", "odom"]
    n = entries[0]["nees_position"]
    assert n["dof"] == 2 and n["mean"] == pytest.approx(2.0, rel=0.15)
    assert entries[0]["ate_m"]["rmse"] == pytest.approx(np.sqrt(3) * sigma, rel=0.1)


def test_same_names_from_two_folders_are_told_apart(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    est_a, ref = write_pair(tmp_path / "a")
    est_b, _ = write_pair(tmp_path / "b")
    assert main_module.main(["evaluate", str(est_a), str(est_b), "-r", str(ref)]) == 0
    out = capsys.readouterr().out
    assert "a/est: 400 of 400" in out and "b/est: 400 of 400" in out


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (None, "no such file or directory"),
        (b"\xff\xfe\x00\x01garbage", "not a text file"),
        (b"0.0 1 2 3\n", ":1: expected 8 columns"),
        (b"# header only\n", "no poses in the file"),
    ],
)
def test_unreadable_inputs_are_one_line_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: bytes | None, message: str
) -> None:
    _, ref = write_pair(tmp_path)
    bad = tmp_path / "bad.tum"
    if content is not None:
        bad.write_bytes(content)
    for args in (["evaluate", str(bad), "-r", str(ref)], ["evaluate", str(ref), "-r", str(bad)]):
        assert main_module.main(args) == 1
        err = capsys.readouterr().err
        assert err.startswith(f"vind: error: {bad}") and message in err
        assert err.count("\n") == 1


def test_clock_mismatch_is_explained(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _, ref = write_pair(tmp_path)
    stamps, pos, q = _reference()
    write_tum(tmp_path / "boot.tum", stamps - stamps[0] + 10**9, pos, q)  # boot-time stamps
    assert main_module.main(["evaluate", str(tmp_path / "boot.tum"), "-r", str(ref)]) == 1
    err = capsys.readouterr().err
    assert err.startswith("vind: error: no sample of boot") and "same base?" in err


def test_bad_option_values(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    est, ref = write_pair(tmp_path)
    assert main_module.main(["evaluate", str(est), "-r", str(ref), "--max-dt-s", "-1"]) == 1
    assert "max_dt_s: expected a finite number ≥ 0 s" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main_module.main(["evaluate", str(est), "-r", str(ref), "--align", "sim3"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit):
        main_module.main(["evaluate", str(est)])  # --reference is required
    assert "--reference" in capsys.readouterr().err
    bad_json = tmp_path / "missing" / "o.json"
    assert main_module.main(["evaluate", str(est), "-r", str(ref), "--json", str(bad_json)]) == 1
    assert f"vind: error: {bad_json}: cannot write" in capsys.readouterr().err


def test_cli_modules_are_light_at_import() -> None:
    code = (
        "import sys\n"
        "import vind.cli.cmd_evaluate, vind.cli.cmd_plot\n"
        "heavy = [m for m in ('matplotlib', 'numpy', 'vind.tools', 'scipy') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=False, timeout=120
    )
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("command", ["evaluate", "plot"])
@pytest.mark.parametrize("option", ["--time-offset-s", "--reference-time-offset-s"])
@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_non_finite_offsets_are_usage_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], command: str, option: str, value: str
) -> None:
    est, ref = write_pair(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main_module.main([command, str(est), "-r", str(ref), f"{option}={value}"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert f"{option}: expected a finite number, got '{value}'" in err
    assert "Traceback" not in err
