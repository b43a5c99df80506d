"""The reader registry: built-in formats describe themselves, probing order, the import graph."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from vind.errors import InteropError
from vind.interop import ReaderSpec, formats_text, open_recording, reader_specs

SRC = Path(__file__).resolve().parents[3] / "src"


def test_built_in_formats_in_probing_order() -> None:
    specs = reader_specs()
    assert [s.name for s in specs][:5] == ["rosbag1", "rosbag2", "asl", "plaza", "labyrinth"]
    assert all(isinstance(s, ReaderSpec) and s.opens for s in specs)
    assert formats_text().startswith("rosbag1: a ROS 1 .bag file, format 2.0; rosbag2: ")


def test_probes_tell_the_formats_apart(tmp_path: Path, shared_data: Path) -> None:
    cases = {
        shared_data / "robot_localization" / "test2_jackal_imu_odom.bag": "rosbag1",
        shared_data / "euroc_v2_03": "asl",
        shared_data / "range_beacons" / "plaza_cmu" / "Plaza1_.mat": "plaza",
        shared_data / "range_beacons" / "labyrinth_tuc": "labyrinth",
    }
    ros2 = tmp_path / "ros2"
    ros2.mkdir()
    (ros2 / "metadata.yaml").write_text("rosbag2_bagfile_information: {}\n")
    cases[ros2] = "rosbag2"
    for path, name in cases.items():
        assert [s.name for s in reader_specs() if s.probe(path)] == [name], path


def test_unreadable_path_lists_every_format(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("x\n")
    with pytest.raises(InteropError) as err:
        open_recording(tmp_path / "notes.txt")
    assert str(err.value) == (
        f"{tmp_path / 'notes.txt'}: not a recording Vind can read; expected one of: "
        + formats_text()
    )


def _imports(path: Path) -> set[str]:
    """Every vind.interop module ``path`` imports, at the top, inside a function, under
    TYPE_CHECKING, or by name (a string constant, as handed to importlib)."""
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Constant) and isinstance(node.value, str):
            names = [node.value]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found |= {n for n in names if n.startswith("vind.interop.") and n.count(".") == 2}
    return found


def test_no_import_cycle_in_interop() -> None:
    pkg = SRC / "vind" / "interop"
    modules = {f"vind.interop.{p.stem}": p for p in pkg.glob("*.py") if p.stem != "__init__"}
    graph = {m: {d for d in _imports(p) if d in modules and d != m} for m, p in modules.items()}
    assert {"vind.interop.asl", "vind.interop.rosbag"} <= graph["vind.interop.readers"]
    done: set[str] = set()

    def visit(m: str, stack: tuple[str, ...]) -> None:
        assert m not in stack, " -> ".join((*stack, m))
        if m in done:
            return
        for d in graph[m]:
            visit(d, (*stack, m))
        done.add(m)

    for m in graph:
        visit(m, ())
    readers_of = {m for m, deps in graph.items() if "vind.interop.readers" in deps}
    assert readers_of == set(), readers_of  # only the package imports the registry
    for reader in ("asl", "ranges", "rosbag"):
        assert "vind.interop.recording" in graph[f"vind.interop.{reader}"]
    assert graph["vind.interop.recording"] == set()


def test_built_in_readers_load_on_first_use() -> None:
    code = (
        "import sys, vind.interop as i\n"
        "assert 'vind.interop.asl' not in sys.modules\n"
        "assert 'vind.interop.rosbag' not in sys.modules\n"
        "i.reader_specs()\n"
        "assert 'vind.interop.asl' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, env={"PYTHONPATH": str(SRC)})
