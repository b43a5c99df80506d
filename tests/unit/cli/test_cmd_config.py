"""`vind config check` and `vind config show`: output, exit codes, error lines."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.cli.main import main
from vind.config import load_config, load_config_text

EXAMPLES = Path(__file__).resolve().parents[3] / "examples" / "config"

VALID = """\
topology:
  sensors:
    odom: {message: Twist2D, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    odom: {rate_hz: 50, driver: {kind: sim}, noise: {std: [0.1, 0.1, 0.05]}}
  filters:
    ekf: {motion_model: cv2d, type: ekf, process_noise: {scalar_identity: 0.01}}
"""


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_check_valid_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, "robot.yaml", VALID)
    base = EXAMPLES / "robot_base.yaml"
    assert main(["config", "check", str(path), str(base)]) == 0
    captured = capsys.readouterr()
    assert captured.out.splitlines() == [
        f"{path}: ok (1 sensor, 1 filter)",
        f"{base}: ok (3 sensors, 2 filters)",
    ]
    assert captured.err == ""


def test_check_one_problem(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, "robot.yaml", VALID.replace("rate_hz: 50", "rate_hz: -100"))
    assert main(["config", "check", str(path)]) == 1
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err == (
        f"vind: error: {path}:8:21: parameters.sensors.odom.rate_hz: expected a positive "
        "number, got -100\n"
    )


def test_check_every_problem_of_every_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = _write(
        tmp_path,
        "bad.yaml",
        VALID.replace("rate_hz: 50", "rate_hx: 50").replace("type: ekf", "type: kff"),
    )
    good = _write(tmp_path, "good.yaml", VALID)
    syntax = _write(tmp_path, "syntax.yaml", "topology: [\n")
    assert main(["config", "check", str(bad), str(good), str(syntax)]) == 1
    captured = capsys.readouterr()
    assert captured.out == f"{good}: ok (1 sensor, 1 filter)\n"
    assert captured.err.splitlines() == [
        f"vind: error: {bad}:8:5: parameters.sensors.odom.rate_hz: missing required option "
        "(expected: number > 0)",
        f"vind: error: {bad}:8:12: parameters.sensors.odom.rate_hx: unknown option, did you "
        "mean 'rate_hz'?",
        f"vind: error: {bad}:10:37: parameters.filters.ekf.type: expected one of 'kf', 'ekf' or "
        "'ukf', got 'kff', did you mean 'kf'?",
        f"vind: error: {syntax}:2:1: invalid YAML: expected the node content, but found "
        "'<stream end>' (while parsing a flow node started at 2:1)",
        "vind: 4 problems found",
    ]
    assert "Traceback" not in captured.err


def test_check_missing_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    missing = tmp_path / "nope.yaml"
    assert main(["config", "check", str(missing)]) == 1
    assert capsys.readouterr().err == (
        f"vind: error: {missing}:1:1: expected an existing configuration file, got '{missing}'\n"
    )


def test_show_lists_every_option(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("version  (one of: 1; default 1)\n    Schema version")
    assert "parameters.sensors.<sensor>.rate_hz  (number > 0; required)\n" in out
    assert "transport.kind  (one of: tcp, ipc, inproc; default tcp)\n" in out


def test_show_yaml_prints_a_valid_commented_example(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show", "--format", "yaml"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("# Vind configuration")
    assert "  # Nominal publishing rate (Hz).  [number > 0; required]\n" in out
    assert load_config_text(out).sensor_names == ("imu0",)


def test_show_markdown(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show", "--format", "markdown"]) == 0
    assert capsys.readouterr().out.startswith("| option | type | default | description |\n")


def test_show_file_prints_the_resolved_config(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    deploy = EXAMPLES / "deployment_lab.yaml"
    assert main(["config", "show", str(deploy)]) == 0
    out = capsys.readouterr().out
    first, rest = out.split("\n", 1)
    assert first == (
        f"# {deploy} resolved: defaults filled in, merged over {EXAMPLES / 'robot_base.yaml'}"
    )
    resolved = _write(tmp_path, "resolved.yaml", out)
    assert "extends" not in rest
    assert load_config(resolved).model_dump(exclude={"extends"}) == load_config(deploy).model_dump(
        exclude={"extends"}
    )


def test_show_file_as_text(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "show", str(EXAMPLES / "robot_base.yaml"), "--format", "text"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert "system.name: pioneer" in lines
    assert "parameters.sensors.wheels.mask: [vx, yaw_rate]" in lines


def test_show_invalid_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path, "robot.yaml", VALID.replace("ekf: {}", "ekf: {hots: x}"))
    assert main(["config", "show", str(path)]) == 1
    assert capsys.readouterr().err == (
        f"vind: error: {path}:5:11: topology.filters.ekf.hots: unknown option, did you mean "
        "'host'?\n"
    )


def test_show_markdown_of_a_file_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    path = str(EXAMPLES / "rl_3d.yaml")
    assert main(["config", "show", path, "--format", "markdown"]) == 1
    assert capsys.readouterr().err == (
        "vind: error: --format markdown applies to the option list (without FILE)\n"
    )


def test_config_alone_prints_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config"]) == 0
    assert "usage: vind config" in capsys.readouterr().out


def test_command_module_is_light_at_import() -> None:
    import subprocess
    import sys

    heavy = "('vind.config', 'pydantic', 'numpy', 'ruamel')"
    code = (
        f"import sys, vind.cli.cmd_config; print(any(m.startswith({heavy}) for m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --- can it run here: drivers and devices -------------------------------------------------------

DEVICES = """\
topology:
  sensors:
    gps: {message: Pose2D, producer: gnss, consumers: {ekf: measurement}}
    imu: {message: imu, consumers: {ekf: input}}
  filters:
    ekf: {}
parameters:
  sensors:
    gps:
      rate_hz: 5
      driver: {kind: nmea, options: {device: %(gps)s}}
      noise: {std: [2.0, 2.0]}
      producer_options: {datum: [47.0, 8.0, 400.0]}
    imu:
      rate_hz: 100
      driver: {kind: %(imu_kind)s, options: {device: %(imu)s}}
      imu: {gyro_noise_density: 1.7e-4, accel_noise_density: 5.9e-4}
  filters:
    ekf: {motion_model: planar_imu, process_noise: {scalar_identity: 0.01}}
"""


def test_check_rejects_an_unknown_driver_kind(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = DEVICES % {"gps": "/dev/null", "imu_kind": "xsens_serial", "imu": "/dev/null"}
    path = _write(tmp_path, "robot.yaml", text)
    for offline in ([], ["--offline"]):  # a kind that does not exist is never fine
        assert main(["config", "check", *offline, str(path)]) == 1
        captured = capsys.readouterr()
        assert captured.out == ""
        assert captured.err.startswith(
            f"vind: error: {path}:16:22: parameters.sensors.imu.driver.kind: no driver "
            "'xsens_serial' on this machine; registered kinds: external, mavlink, nmea, "
            "process, replay, sim"
        )


def test_check_rejects_missing_devices_unless_offline(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gone = tmp_path / "ttyUSB0"
    text = DEVICES % {"gps": str(gone), "imu_kind": "mavlink", "imu": "udp://0.0.0.0:14550"}
    path = _write(tmp_path, "robot.yaml", text)
    assert main(["config", "check", str(path)]) == 1
    captured = capsys.readouterr()
    assert captured.err == (
        f"vind: error: {path}:11:46: parameters.sensors.gps.driver.options.device: no device "
        f"{gone} on this machine (unplugged? --offline skips this check)\n"
    )
    assert main(["config", "check", "--offline", str(path)]) == 0
    assert capsys.readouterr().out == f"{path}: ok (2 sensors, 1 filter)\n"
    gone.write_text("")  # now there is something at the path: the check passes
    assert main(["config", "check", str(path)]) == 0


def test_check_rejects_options_a_driver_does_not_take(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = DEVICES % {"gps": "/dev/null", "imu_kind": "mavlink", "imu": "/dev/null, bod: 9600"}
    path = _write(tmp_path, "robot.yaml", text)
    assert main(["config", "check", "--offline", str(path)]) == 1
    err = capsys.readouterr().err
    assert f"{path}:16:31: parameters.sensors.imu.driver.options: driver 'mavlink' takes no " in err
    assert "option 'bod'; its options: baud, board_frame," in err


def test_the_lab_deployment_uses_drivers_that_exist(capsys: pytest.CaptureFixture[str]) -> None:
    lab = EXAMPLES / "deployment_lab.yaml"
    assert main(["config", "check", "--offline", str(lab)]) == 0
    assert capsys.readouterr().out == f"{lab}: ok (4 sensors, 2 filters)\n"
    # on this machine the robot's devices are not plugged in
    assert main(["config", "check", str(lab)]) == 1
    err = capsys.readouterr().err
    assert "parameters.sensors.xsens.driver.options.device: no device /dev/ttyACM0" in err


def test_check_names_a_missing_required_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    text = DEVICES % {"gps": "/dev/null", "imu_kind": "mavlink", "imu": "/dev/null"}
    text = text.replace("{kind: nmea, options: {device: /dev/null}}", "{kind: nmea}")
    path = _write(tmp_path, "robot.yaml", text)
    assert main(["config", "check", "--offline", str(path)]) == 1
    assert capsys.readouterr().err == (
        f"vind: error: {path}:11:7: parameters.sensors.gps.driver.options.device: required by "
        "driver 'nmea' (serial device path, tcp://HOST:PORT, or a file (replayed) / FIFO)\n"
    )


def test_check_rejects_a_missing_recording_of_a_replay_driver_unless_offline(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gone = tmp_path / "run.bag"
    text = DEVICES % {"gps": "/dev/null", "imu_kind": "replay", "imu": "/dev/null"}
    text = text.replace(
        "{kind: replay, options: {device: /dev/null}}",
        f"{{kind: replay, options: {{file: {gone}}}}}",
    )
    path = _write(tmp_path, "robot.yaml", text)
    assert f"file: {gone}" in path.read_text()
    assert main(["config", "check", str(path)]) == 1
    err = capsys.readouterr().err
    assert "driver.options.file: no recording" in err and str(gone) in err
    assert main(["config", "check", "--offline", str(path)]) == 0
    capsys.readouterr()
    gone.write_bytes(b"")
    assert main(["config", "check", str(path)]) == 0


SECURE = VALID.replace(
    "topology:\n", "security: {enabled: true, keys_dir: %(keys)s}\ntopology:\n", 1
)


def test_check_names_missing_keys_unless_offline(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    keys = tmp_path / "keys"
    path = _write(tmp_path, "robot.yaml", SECURE % {"keys": keys})
    assert main(["config", "check", str(path)]) == 1
    err = capsys.readouterr().err
    assert f"{path}:1:" in err and "security.keys_dir: expected a keys folder" in err, err
    assert main(["config", "check", "--offline", str(path)]) == 0
    capsys.readouterr()
    # the folder with the directory's pair only: the filter node's pair is named, with the
    # command that makes it
    assert main(["keys", "generate", "directory", "--dir", str(keys)]) == 0
    capsys.readouterr()
    assert main(["config", "check", str(path)]) == 1
    err = capsys.readouterr().err
    assert "expected a key pair for ekf, odom in" in err, err
    assert f"vind keys generate ekf --dir {keys}" in err, err
    for name in ("ekf", "odom"):
        assert main(["keys", "generate", name, "--dir", str(keys)]) == 0
    capsys.readouterr()
    assert main(["config", "check", str(path)]) == 0


def test_check_recognises_a_calibration_configuration(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    euroc = EXAMPLES.parent / "euroc" / "calibration.yaml"
    assert main(["config", "check", str(euroc)]) == 0
    assert capsys.readouterr().out == f"{euroc}: ok (calibration: 2 sensors, reference imu0)\n"
    bad = _write(
        tmp_path,
        "calib.yaml",
        "version: 1\nreference: imu0\nsensors:\n  imu0: {modality: imux}\n",
    )
    assert main(["config", "check", str(bad)]) == 1
    err = capsys.readouterr().err
    assert f"{bad}:4:20: sensors.imu0.modality: expected one of 'imu'" in err, err


def test_explain_reads_a_non_utf8_file_as_check_does(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "nonutf8.yaml"
    path.write_bytes(b"version: 1\nsystem: {name: \xff\xfe}\n")
    assert main(["config", "check", str(path)]) == 1
    checked = capsys.readouterr().err
    assert main(["config", "explain", str(path)]) == 1
    explained = capsys.readouterr().err
    assert explained == checked
    # at the line and column of the first bad byte, as an editor counts them
    assert explained.startswith(f"vind: error: {path}:2:16: expected a readable configuration file")
    assert "not UTF-8 text: byte 0xff" in explained and explained.count("\n") == 1
