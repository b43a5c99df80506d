"""vind.config.text: key paths, values and suggestions as problem messages write them."""

from __future__ import annotations

from vind.config.text import EXPECTED_OF_ERROR_TYPE, dotted, one_of, show, suggest, suggestion


def test_dotted_key_paths() -> None:
    assert dotted(("parameters", "sensors", "imu0", "std", 2)) == "parameters.sensors.imu0.std[2]"
    assert dotted(("hosts", "lab pc", "address")) == "hosts['lab pc'].address"
    assert dotted(()) == ""


def test_show_renders_values_as_the_file_wrote_them() -> None:
    assert show(None) == "null"
    assert show(True) == "true"
    assert show(-100) == "-100"
    assert show("100") == "'100'"
    assert show([1, 2.5, None]) == "[1, 2.5, null]"
    assert show({"a": 1}) == "{a: 1}"
    assert show("x" * 100).endswith("...'") and len(show("x" * 100)) == 62
    assert show(list(range(100))) == "a list of 100 items"


def test_suggestions_for_a_misspelt_key() -> None:
    assert suggest("rate_HZ", ["rate_hz", "topic"]) == "rate_hz"
    assert suggest("zzz", ["rate_hz", "topic"]) is None
    assert suggestion("topik", ["rate_hz", "topic"]) == ", did you mean 'topic'?"
    assert suggestion("zzz", ["rate_hz"]) == ""


def test_one_of_lists_the_choices() -> None:
    assert one_of(["kf"]) == "'kf'"
    assert one_of(["kf", "ekf", "ukf"]) == "'kf', 'ekf' or 'ukf'"


def test_pydantic_error_phrases() -> None:
    assert EXPECTED_OF_ERROR_TYPE["float_type"] == "a number"
    assert EXPECTED_OF_ERROR_TYPE["model_type"] == "a mapping"
