"""Option docs generated from the schema; the commented example; YAML output."""

from __future__ import annotations

import re
from pathlib import Path

from pydantic import BaseModel

from vind.config import VindConfig, describe_options, dump_yaml, example_yaml, load_config_text
from vind.config import schema as schema_module
from vind.config.options import flat_lines, format_options, type_text

ROOT = Path(__file__).resolve().parents[3]


def _models() -> list[type[BaseModel]]:
    here = schema_module.__name__
    return [
        obj
        for obj in vars(schema_module).values()
        if isinstance(obj, type)
        and issubclass(obj, BaseModel)
        and obj.__module__ == here
        and not obj.__name__.startswith("_")
    ]


def test_every_field_of_every_model_is_described() -> None:
    options = describe_options()
    paths = [o.path for o in options]
    assert len(paths) == len(set(paths))
    leaf_names = {p.rsplit(".", 1)[-1] for p in paths}
    for model in _models():
        for name, info in model.model_fields.items():
            assert name in leaf_names, f"{model.__name__}.{name} missing from describe_options()"
            assert info.description, f"{model.__name__}.{name} has no doc"
    assert all(o.doc and o.type for o in options)


def test_option_docs_examples() -> None:
    by_path = {o.path: o for o in describe_options()}
    rate = by_path["parameters.sensors.<sensor>.rate_hz"]
    assert (rate.type, rate.default, rate.required) == ("number > 0", "required", True)
    kind = by_path["transport.kind"]
    assert (kind.type, kind.default) == ("one of: tcp, ipc, inproc", "tcp")
    assert by_path["directory.endpoint"].default == '"tcp://127.0.0.1:5550"'
    assert by_path["topology.sensors.<sensor>.consumers"].type == (
        "mapping <filter> -> one of: input, measurement"
    )
    assert by_path["topology.sensors"].section
    assert by_path["parameters.sensors.<sensor>.extrinsic.translation"].type == "list of 3 numbers"
    assert by_path["parameters.sensors.<sensor>.noise.covariance"].type == (
        "matrix (list of rows of numbers) or null"
    )
    assert by_path["parameters.filters.<filter>.initial_state"].type == (
        "list of numbers or mapping <name> -> number or null"
    )
    assert by_path["parameters.filters.<filter>.ukf.alpha"].type == "number > 0, <= 1"
    assert by_path["parameters.filters.<filter>.initial_covariance"].default == (
        "{scalar_identity: 1.0}"
    )


def test_type_text_of_plain_types() -> None:
    assert type_text(bool) == "boolean"
    assert type_text(int | None) == "integer or null"


def test_commented_example_is_valid_and_holds_every_option() -> None:
    text = example_yaml()
    config = load_config_text(text, "example.yaml")
    assert config.sensor_names == ("imu0",)
    assert config.filter_names == ("ekf",)
    keys = {m.group(1) for m in re.finditer(r"^[\s#]*([a-z_0-9]+):", text, re.MULTILINE)}
    for option in describe_options():
        leaf = option.path.rsplit(".", 1)[-1]
        assert leaf in keys, f"{option.path} not in the example"


def test_text_and_markdown_formats() -> None:
    text = format_options()
    assert "parameters.sensors.<sensor>.rate_hz  (number > 0; required)\n" in text
    assert "    Nominal publishing rate (Hz).\n" in text
    markdown = format_options(markdown=True)
    assert markdown.startswith("| option | type | default | description |\n|---|---|---|---|\n")
    assert "| `transport.kind` | one of: tcp, ipc, inproc | `tcp` |" in markdown


def test_docs_page_lists_every_option() -> None:
    page = (ROOT / "docs" / "configuration.md").read_text(encoding="utf-8")
    for option in describe_options():
        assert f"`{option.path}`" in page, f"{option.path} missing from docs/configuration.md"


def test_dump_yaml_round_trips_resolved_configs() -> None:
    for path in sorted((ROOT / "examples" / "config").glob("*.yaml")):
        from vind.config import load_config

        config = load_config(path)
        text = dump_yaml(config.model_dump(mode="json", exclude={"extends"}))
        again = load_config_text(text, "resolved.yaml")
        assert again.model_dump(exclude={"extends"}) == config.model_dump(exclude={"extends"})


def test_dump_yaml_quotes_what_would_change_type() -> None:
    text = dump_yaml(
        {"a": "yes", "b": "1.5", "c": "tcp://x:1", "d": "plain", "e": None, "f": [1.0, "no"]}
    )
    assert text == 'a: "yes"\nb: "1.5"\nc: "tcp://x:1"\nd: plain\ne: null\nf: [1.0, "no"]\n'


def test_flat_lines() -> None:
    assert flat_lines({"a": {"b": 1, "c": [1, 2]}, "d": {}}) == ["a.b: 1", "a.c: [1, 2]", "d: {}"]


def test_vind_config_is_the_root() -> None:
    assert describe_options()[0].path == next(iter(VindConfig.model_fields))
