"""docs/extending.md, "Add a recording reader", followed step by step: the recipe's files become
a real distribution (a ``*.dist-info`` with its entry points) in a temporary directory; the
reader is found through its entry point by ``open_recording`` in this process and by the
``replay`` driver of a node process ``vind run`` starts.
"""

from __future__ import annotations

import argparse
import re
import socket
import sys
import textwrap
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vind.errors import InteropError
from vind.interop import (
    ReaderSpec,
    Recording,
    formats_text,
    open_recording,
    reader_specs,
    readers,
    register_reader,
)
from vind.msg import MessageKind
from vind.node.launcher import Launcher
from vind.node.node import Node, NodeOptions
from vind.transport.options import DirectoryOptions

ROOT = Path(__file__).resolve().parents[2]
T0_NS = 1_700_000_000_000_000_123  # beyond 2**53: the stamps must survive as integers
# 2 minutes at 10 Hz: a node process that starts late (a loaded machine) still finds rows ahead
# (a paced driver skips what is already past when it starts)
ROWS = [(T0_NS + i * 100_000_000, 0.25 * i, -0.5 * i, 0.01 * i) for i in range(1200)]


def recipe_files(section: str) -> dict[str, str]:
    """The ``# file:`` blocks of one section of docs/extending.md, by file name."""
    text = (ROOT / "docs" / "extending.md").read_text(encoding="utf-8")
    body = text.split(f"## {section}\n", 1)[1].split("\n## ", 1)[0]
    files: dict[str, str] = {}
    for block in re.findall(r"```[a-z]*\n(.*?)```", body, flags=re.S):
        code = textwrap.dedent(block)
        first, _, rest = code.partition("\n")
        if first.startswith("# file: "):
            files[first.removeprefix("# file: ").strip()] = rest
    return files


def install(files: dict[str, str], site: Path) -> None:
    """What ``pip install`` leaves in ``site``: the modules and ``<name>-<version>.dist-info``
    with METADATA and the entry points of the recipe's pyproject.toml."""
    project = tomllib.loads(files["pyproject.toml"])["project"]
    for name, text in files.items():
        if name.endswith(".py"):
            (site / name).write_text(text, encoding="utf-8")
    dist = site / f"{project['name'].replace('-', '_')}-{project['version']}.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text(
        f"Metadata-Version: 2.1\nName: {project['name']}\nVersion: {project['version']}\n",
        encoding="utf-8",
    )
    (dist / "entry_points.txt").write_text(
        "".join(
            f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n"
            for group, eps in project["entry-points"].items()
        ),
        encoding="utf-8",
    )


def _help(command: str) -> str:
    from vind.cli.main import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return str(sub.choices[command].format_help())


def write_track(path: Path) -> Path:
    lines = ["# stamp_ns,x_m,y_m,yaw_rad"] + [f"{t},{x!r},{y!r},{w!r}" for t, x, y, w in ROWS]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.fixture
def files() -> dict[str, str]:
    got = recipe_files("Add a recording reader")
    assert set(got) == {"toy_reader.py", "pyproject.toml", "track.yaml"}
    return got


@pytest.fixture
def site(files: dict[str, str], tmp_path: Path) -> Path:
    where = tmp_path / "site"
    where.mkdir()
    install(files, where)
    return where


@pytest.fixture
def fresh_registry() -> Iterator[None]:
    readers.refresh_entry_points()
    yield
    readers.refresh_entry_points()
    sys.modules.pop("toy_reader", None)


def test_entry_point_reader_reads_through_open_recording(
    site: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh_registry: None
) -> None:
    track = write_track(tmp_path / "track.poses.csv")
    with pytest.raises(InteropError, match="not a recording Vind can read") as before:
        open_recording(track)
    assert "poses-csv" not in str(before.value)
    monkeypatch.syspath_prepend(str(site))
    readers.refresh_entry_points()
    names = [s.name for s in reader_specs()]
    assert names == [
        "rosbag1",
        "rosbag2",
        "asl",
        "plaza",
        "labyrinth",
        "vind-mcap",
        "vind-mat",
        "broad",
        "poses-csv",
    ]
    assert "poses-csv: a *.poses.csv file of stamp_ns,x_m,y_m,yaw_rad rows" in formats_text()
    rec = open_recording(track)
    assert list(rec.streams) == ["track#pose"]
    batch = rec.stream("track#pose")
    assert batch.kind is MessageKind.POSE2D
    np.testing.assert_array_equal(batch.stamps_ns, [r[0] for r in ROWS])
    np.testing.assert_array_equal(batch.values, [r[1:] for r in ROWS])
    assert open_recording(track, reader="poses-csv").stream("track#pose").stamps_ns[0] == T0_NS
    # vind replay --help and vind calibrate --help list it, from the registry
    for command in ("replay", "calibrate"):
        page = " ".join(_help(command).split())
        assert "Recording formats: rosbag1: a ROS 1 .bag file" in page
        assert "poses-csv: a *.poses.csv file of stamp_ns,x_m,y_m,yaw_rad rows." in page
    # the error for an unreadable path lists the plugin with the built-in formats
    other = tmp_path / "other.txt"
    other.write_text("hello\n")
    with pytest.raises(InteropError, match=r"expected one of: rosbag1: .*; poses-csv: a \*\.p"):
        open_recording(other)
    with pytest.raises(InteropError, match=r"no reader 'csv'; the readers: rosbag1, .*poses-csv"):
        open_recording(track, reader="csv")
    with pytest.raises(InteropError, match=r"bad.poses.csv: expected rows stamp_ns"):
        (tmp_path / "bad.poses.csv").write_text("# stamp_ns,x_m,y_m,yaw_rad\n1,2,x,4\n")
        open_recording(tmp_path / "bad.poses.csv")


def test_register_reader_in_process(tmp_path: Path, fresh_registry: None) -> None:
    def probe(path: Path) -> bool:
        return path.suffix == ".never"

    def read(path: Path) -> Recording:
        return Recording(f"never:{path.name}")

    spec = ReaderSpec("never", "a .never file", probe, read)
    with pytest.raises(ValueError, match="a reader named 'asl' exists"):
        register_reader(ReaderSpec("asl", "again", probe, spec.read))
    with pytest.raises(TypeError, match="expected a ReaderSpec"):
        register_reader(probe)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="expected a short name"):
        ReaderSpec("a b", "x", probe, spec.read)
    register_reader(spec)
    try:
        assert reader_specs()[-1] is spec
        assert "never: a .never file" in formats_text()
        (tmp_path / "x.never").write_text("")
        assert open_recording(tmp_path / "x.never").source == "never:x.never"
    finally:
        readers._REGISTERED.remove(spec)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.integration
def test_replay_driver_reads_with_the_plugin_under_vind_run(
    files: dict[str, str], site: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    write_track(tmp_path / "track.poses.csv")
    text = files["track.yaml"].replace("file: track.poses.csv", f"file: {tmp_path}/track.poses.csv")
    config = tmp_path / "track.yaml"
    config.write_text(text + f'directory: {{endpoint: "tcp://127.0.0.1:{_free_port()}"}}\n')
    # installed for the node processes only
    monkeypatch.setenv("PYTHONPATH", str(site))
    launcher = Launcher(config, log_dir=tmp_path / "logs")
    got: list[Any] = []
    monitor: Node | None = None
    try:
        launcher.start(start_delay_s=1.5)
        opts = NodeOptions(
            directory=DirectoryOptions(endpoint=launcher.directory_endpoint), status_period_s=0
        )
        monitor = Node("monitor", opts)
        monitor.subscribe("track", got.append, MessageKind.POSE2D)
        monitor.start()
        deadline = time.monotonic() + 90
        while len(got) < 10:
            launcher.poll()
            logs = "".join(p.read_text() for p in sorted((tmp_path / "logs").glob("*.log")))
            assert not [e for e in launcher.events if e.what == "exited"], logs
            assert time.monotonic() < deadline, f"{len(got)} messages; {launcher.events}; {logs}"
            time.sleep(0.05)
    finally:
        if monitor is not None:
            monitor.close()
        launcher.stop()
    # the replay driver maps the recording's first stamp onto the run's origin
    for m in got:
        i = round((m.stamp_ns - launcher.start_ns) / 100_000_000)
        assert m.stamp_ns == launcher.start_ns + i * 100_000_000
        np.testing.assert_array_equal(m.values, ROWS[i][1:])
    assert "toy_reader" not in sys.modules
