"""The launcher's node-process environment: the child gets the parent's sys.path."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from vind.node.launcher import child_environment


def test_pythonpath_first_then_this_process_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    added = tmp_path / "added"
    monkeypatch.syspath_prepend(str(added))
    env = child_environment({"PYTHONPATH": f"/opt/plugins{os.pathsep}", "HOME": "/h"})
    entries = env["PYTHONPATH"].split(os.pathsep)
    assert entries[0] == "/opt/plugins"
    assert entries[1:] == [p for p in sys.path if p and p != "/opt/plugins"]
    assert str(added) in entries and env["HOME"] == "/h"


def test_child_sees_the_parent_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "only_here_mod.py").write_text("VALUE = 7\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    code = "import only_here_mod, vind.node.launcher; print(only_here_mod.VALUE)"
    out = subprocess.run(
        [sys.executable, "-c", code], env=child_environment(), capture_output=True, check=True
    )
    assert out.stdout.strip() == b"7"
