"""config.init: starting configurations and the questionnaire."""

from __future__ import annotations

import itertools

import pytest

from vind.config import load_config_text
from vind.config.init import (
    SENSOR_KINDS,
    InitAnswers,
    parse_sensor_list,
    questionnaire,
    starter_config,
)


@pytest.mark.parametrize("planar", [False, True])
@pytest.mark.parametrize("filter_type", ["ekf", "ukf"])
def test_every_combination_of_sensors_loads(planar: bool, filter_type: str) -> None:
    # every subset with the EKF; the UKF only changes the filter block: the full set suffices
    sizes = range(1, len(SENSOR_KINDS) + 1) if filter_type == "ekf" else [len(SENSOR_KINDS)]
    for r in sizes:
        for combo in itertools.combinations(SENSOR_KINDS, r):
            text = starter_config(InitAnswers(combo, planar=planar, filter_type=filter_type))
            config = load_config_text(text)
            assert config.sensor_names == combo
            f = config.filter("ekf")
            assert (f.params.type, f.params.two_d) == (filter_type, planar)


def test_the_written_file_explains_itself() -> None:
    text = starter_config(InitAnswers(("imu", "odom", "gnss"), datum=(42.0, -71.0, 7.0)))
    assert text.startswith(
        "# Vind configuration written by `vind config init --sensors imu,odom,gnss`"
    )
    assert "vind config check THIS_FILE" in text
    assert "remove_gravity: true" in text
    assert "producer_options: {datum: [42.0, -71.0, 7.0]}" in text
    assert "frames: {world: enu, body: base_link}" in text
    config = load_config_text(text)
    assert config.sensor("gnss").producer == "gnss"
    assert config.sensor("odom").components == ("vx", "vy", "vz", "yaw_rate")
    assert all(len(line) <= 100 for line in text.splitlines() if line.lstrip().startswith("#"))


def test_without_a_datum_the_stand_in_is_said_to_be_one() -> None:
    text = starter_config(InitAnswers(("gnss",)))
    assert "0, 0, 0 is a" in text and "stand-in" in text


def test_planar_masks() -> None:
    config = load_config_text(starter_config(InitAnswers(("imu", "odom"), planar=True)))
    assert config.sensor("imu").components == ("yaw_rate", "ax", "ay")
    assert config.sensor("odom").message == "Twist2D"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "expected at least one sensor"),
        ("imu,lidar", "unknown sensor 'lidar'; expected one of imu, odom, gnss, pose, vo"),
        ("imu,imu", "sensor imu given twice"),
    ],
)
def test_sensor_list_errors(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_sensor_list(text)


def test_questionnaire_asks_again_after_a_wrong_answer() -> None:
    answers = iter(
        [
            "my-bot",
            "imu,lidar",
            "imu,gnss",
            "4d",
            "2d",
            "",
            "-5",
            "20",
            "",
            "200",
            "/navsat/fix",
            "",
            "42.37, -71.14, 7.3",
        ]
    )
    prompts: list[str] = []
    told: list[str] = []

    def ask(prompt: str) -> str:
        prompts.append(prompt)
        return next(answers)

    got = questionnaire(ask, told.append)
    assert got.name == "my-bot"
    assert got.sensors == ("imu", "gnss")
    assert got.planar is True
    assert got.filter_type == "ekf"
    assert got.output_rate_hz == 20.0
    assert got.rates == {"imu": 200.0, "gnss": 5.0}
    assert got.topics == {"imu": "/imu/data", "gnss": "/navsat/fix"}
    assert got.datum == (42.37, -71.14, 7.3)
    assert told == [
        "  unknown sensor 'lidar'; expected one of imu, odom, gnss, pose, vo; try again",
        "  expected 2d or 3d; try again",
        "  expected a positive number, got '-5'; try again",
    ]
    assert prompts[0] == "System name [robot]: "
    config = load_config_text(starter_config(got))
    assert config.sensor("gnss").params.driver.options["topic"] == "/navsat/fix"
    assert config.sensor("imu").params.rate_hz == 200.0


def test_questionnaire_stops_at_the_end_of_the_input() -> None:
    answers = iter(["bot"])

    def ask(prompt: str) -> str:
        try:
            return next(answers)
        except StopIteration:
            raise EOFError from None

    with pytest.raises(EOFError):
        questionnaire(ask, print)
