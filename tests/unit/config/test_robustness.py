"""Whatever is broken in a file, loading ends in a config or a ConfigError of problem lines."""

from __future__ import annotations

import re

from hypothesis import given, settings
from hypothesis import strategies as st

from vind.config import load_config_text
from vind.errors import ConfigError

from ._helpers import BASE

_LINES = BASE.splitlines(keepends=True)
_GARBAGE = [
    "-1", "0", "null", "[]", "{}", "x", "1e400", ".nan", "!!int x", "!x 1", "&a 1", "*nope",
    ": :", "'", '"', "[1, [2]]", "{a: {b: c}}", "yes", "0x1F", "  extra: 1", "- item",
    "imu", "Pose3D", "input", "measurement", "ekf", "cv2d", "kf", "[x, y, yaw]", "<<: {}",
]  # fmt: skip
_PROBLEM = re.compile(r"^robot\.yaml:\d+:\d+: \S.*$")


@st.composite
def broken_texts(draw: st.DrawFn) -> str:
    lines = list(_LINES)
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines) - 1))
        action = draw(st.sampled_from(["replace_value", "delete", "duplicate", "insert"]))
        line = lines[i]
        if action == "replace_value" and ":" in line:
            head = line.split(":", 1)[0]
            lines[i] = f"{head}: {draw(st.sampled_from(_GARBAGE))}\n"
        elif action == "delete":
            del lines[i]
        elif action == "duplicate":
            lines.insert(i, line)
        else:
            indent = " " * draw(st.sampled_from([0, 2, 4, 6]))
            lines.insert(i, f"{indent}{draw(st.sampled_from(_GARBAGE))}\n")
        if not lines:
            break
    return "".join(lines)


@settings(max_examples=150)
@given(broken_texts())
def test_broken_files_give_problem_lines_not_exceptions(text: str) -> None:
    try:
        load_config_text(text, "robot.yaml")
    except ConfigError as err:
        assert err.problems
        for line in err.problems:
            assert _PROBLEM.match(line), line
        assert len(set(err.problems)) == len(err.problems)
