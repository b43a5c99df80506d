"""`vind config explain`, `config init` and `config from-robot-localization` as a user runs them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from vind.cli.main import main
from vind.config import load_config

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = ROOT / "examples"
FIXTURES = ROOT / "tests" / "fixtures" / "robot_localization"


def _vind(*args: str, stdin: str = "") -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.run(
        [sys.executable, "-m", "vind", *args],
        input=stdin,
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
        check=False,
    )


def test_explain_prints_every_section(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "explain", str(EXAMPLES / "config" / "rl_3d.yaml")]) == 0
    out = capsys.readouterr().out
    for section in (
        "## Topology",
        "## Filter ekf_odom",
        "## Filter ekf_map",
        "## Warnings",
        "## Options (effective value, origin)",
    ):
        assert section in out
    assert "warning: filter ekf_odom: cannot observe x, y, z, yaw with its sensors" in out
    assert "warning: filter ekf_map: yaw observable only while the robot moves" in out


def test_explain_dot_and_no_options(capsys: pytest.CaptureFixture[str]) -> None:
    path = str(EXAMPLES / "robot_localization" / "bag2_ekf.yaml")
    assert main(["config", "explain", path, "--dot"]) == 0
    assert capsys.readouterr().out.startswith('digraph "jackal-bag2" {\n')
    assert main(["config", "explain", path, "--no-options"]) == 0
    assert "## Options" not in capsys.readouterr().out


def test_explain_of_a_bad_file_is_an_error_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    missing = tmp_path / "nope.yaml"
    assert main(["config", "explain", str(missing)]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"vind: error: {missing}:1:1: expected a readable configuration file")
    assert "Traceback" not in err


def test_init_writes_a_file_that_check_accepts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "robot.yaml"
    assert main(["config", "init", "--sensors", "imu,odom,gnss", "-o", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"wrote {out}" in err and "gnss datum set to 0, 0, 0" in err
    assert main(["config", "check", str(out)]) == 0
    assert capsys.readouterr().out == f"{out}: ok (3 sensors, 1 filter)\n"
    # a second run does not overwrite
    assert main(["config", "init", "--sensors", "imu", "-o", str(out)]) == 1
    assert f"{out} exists; give --force" in capsys.readouterr().err
    assert main(["config", "init", "--sensors", "imu", "-o", str(out), "--force"]) == 0
    assert load_config(out).sensor_names == ("imu",)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--sensors", "imu,sonar"], "--sensors: unknown sensor 'sonar'"),
        (["--sensors", "gnss", "--datum", "north"], "--datum: expected LAT,LON,ALT, got 'north'"),
        # named by the option, not by a line of the generated text the user never saw
        (["--sensors", "gnss", "--datum", "100,400,0"], "--datum: expected a latitude in [-90"),
        (["--sensors", "imu", "--name", "a}, x: {b"], "--name: expected a name (a letter, "),
        (["--sensors", "imu", "--name", "123"], "--name: expected a name"),
    ],
)
def test_init_errors(args: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["config", "init", *args]) == 1
    assert message in capsys.readouterr().err


def test_init_questionnaire_in_a_real_process(tmp_path: Path) -> None:
    out = tmp_path / "asked.yaml"
    answers = "lab-bot\nimu,odom,pose\n2d\nukf\n50\n\n200\n/wheels\n\n\n\n"
    done = _vind("config", "init", "-o", str(out), stdin=answers)
    assert done.returncode == 0, done.stderr
    assert "System name [robot]: " in done.stderr
    assert "Sensors, comma-separated (imu, odom, gnss, pose, vo) [imu,odom]: " in done.stderr
    config = load_config(out)
    assert config.system.name == "lab-bot"
    assert config.sensor_names == ("imu", "odom", "pose")
    f = config.filter("ekf")
    assert (f.params.type, f.params.two_d, f.params.output_rate_hz) == ("ukf", True, 50.0)
    assert config.sensor("imu").params.rate_hz == 200.0
    assert config.sensor("odom").params.driver.options["topic"] == "/wheels"


def test_init_questionnaire_ends_cleanly_at_end_of_input() -> None:
    done = _vind("config", "init", stdin="bot\n")
    assert done.returncode == 1
    assert done.stderr.splitlines()[-1] == (
        "vind: error: config init: the input ended before every question was answered "
        "(give --sensors to write a configuration without questions)"
    )
    assert "Traceback" not in done.stderr


def test_from_robot_localization_writes_and_names_what_it_dropped(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "husky.yaml"
    args = [
        "config",
        "from-robot-localization",
        str(FIXTURES / "bag1_ekf_ros2.yaml"),
        "-o",
        str(out),
        "--mount",
        "imu0=0,-0.3,0.52,-90,0,90",
        "--rate",
        "odom0=10",
        "--rate",
        "imu0=30",
    ]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "not carried over (10):" in err
    assert "test_ekf_localization_node_bag1_ekf.odom0_queue_size: Vind queues" in err
    assert "odom0: robot_localization takes its mounting from tf" in err
    assert f"wrote {out}" in err
    text = out.read_text()
    assert "#   test_ekf_localization_node_bag1_ekf.debug_out_file: no debug file in Vind" in text
    assert main(["config", "check", str(out)]) == 0
    config = load_config(out)
    assert config.system.name == "husky"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (
            ["--rate", "odom0=fast"],
            "--rate: expected INPUT=HZ with a positive rate, got 'odom0=fast'",
        ),
        (["--mount", "imu0=1,2"], "--mount: expected NAME=x,y,z,yaw,pitch,roll"),
        (["--replay", "x.bag"], "--replay needs --replay-output DIR"),
        (["--replay-output", "out"], "--replay-output goes with --replay RECORDING"),
    ],
)
def test_from_robot_localization_errors(
    extra: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["config", "from-robot-localization", str(FIXTURES / "wildcard_ros2.yaml"), *extra]
    assert main(args) == 1
    assert message in capsys.readouterr().err
