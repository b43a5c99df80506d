"""vind.config.source: YAML with positions, extends, sorted problems and their error."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.config.source import Mark, config_error, load_document, sort_problems
from vind.errors import ConfigError


def test_every_value_keeps_its_position() -> None:
    doc, problems = load_document("a:\n  b: 1\n  c: [x, y]\n", "f.yaml", Path())
    assert not problems
    assert doc.data == {"a": {"b": 1, "c": ["x", "y"]}}
    assert doc.values[("a", "b")] == Mark("f.yaml", 2, 6)
    assert doc.keys[("a", "c")] == Mark("f.yaml", 3, 3)
    assert str(doc.problem(("a", "c", 1), "bad")) == "f.yaml:3:10: a.c[1]: bad"
    # a missing path points at its nearest existing parent
    assert doc.mark(("a", "zz")) == Mark("f.yaml", 1, 1)


def test_every_duplicate_key_is_reported() -> None:
    _, problems = load_document("a: 1\na: 2\nb: 1\nb: 3\n", "f.yaml", Path())
    assert [p.mark.line for p in problems] == [2, 4]
    assert all("duplicate" in p.message for p in problems)


def test_extends_merges_and_points_into_the_base(tmp_path: Path) -> None:
    (tmp_path / "base.yaml").write_text("a: {b: 1, c: 2}\n", encoding="utf-8")
    doc, problems = load_document("extends: base.yaml\na: {c: 3}\n", "top.yaml", tmp_path)
    assert not problems
    assert doc.data["a"] == {"b": 1, "c": 3}
    assert doc.values[("a", "b")].file.endswith("base.yaml")
    assert doc.values[("a", "c")].file == "top.yaml"
    assert doc.files[0] == "top.yaml"


def test_problems_sorted_by_file_then_position_without_repeats() -> None:
    doc, _ = load_document("a: 1\nb: 2\n", "f.yaml", Path())
    late, early = doc.problem(("b",), "second"), doc.problem(("a",), "first")
    assert sort_problems(doc, [late, early, late]) == [early, late]


def test_config_error_holds_every_problem() -> None:
    one = config_error(["f.yaml:1:1: a: bad"])
    assert isinstance(one, ConfigError) and str(one) == "f.yaml:1:1: a: bad"
    many = config_error(["p1", "p2"], "calibration configuration")
    assert str(many).startswith("2 problems in the calibration configuration:")
    assert many.problems == ["p1", "p2"]
    with pytest.raises(ConfigError, match="p1"):
        raise many
