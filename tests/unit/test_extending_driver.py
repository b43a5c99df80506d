"""docs/extending.md, "Add a driver", followed step by step: the recipe's files become a real
distribution (a ``*.dist-info`` with its entry points) in a temporary directory, and the
processes ``vind run`` starts find the driver, through ``PYTHONPATH`` or as ``module:callable``.
"""

from __future__ import annotations

import argparse
import os
import re
import socket
import sys
import textwrap
import time
import tomllib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vind.config import load_config_text
from vind.errors import ConfigError
from vind.msg import MessageKind
from vind.node import InprocSystem, Node, NodeOptions, drivers
from vind.node.launcher import Launcher, child_environment
from vind.transport.options import DirectoryOptions

ROOT = Path(__file__).resolve().parents[2]
STEP_M = 0.5
PERIOD_NS = 50_000_000  # rate_hz 20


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
    groups = project["entry-points"]
    (dist / "entry_points.txt").write_text(
        "".join(
            f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n"
            for group, eps in groups.items()
        ),
        encoding="utf-8",
    )


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def files() -> dict[str, str]:
    got = recipe_files("Add a driver")
    assert set(got) == {"toy_driver.py", "pyproject.toml", "counter.yaml"}
    return got


@pytest.fixture
def fresh_registry() -> Iterator[None]:
    drivers.refresh_entry_points()
    yield
    drivers.refresh_entry_points()
    sys.modules.pop("toy_driver", None)


def run_and_receive(
    config: Path, wanted: int, *, on_start: Callable[[Launcher], None] | None = None
) -> tuple[Launcher, list[Any]]:
    """``vind run config`` (its supervisor, with real node processes) until a subscriber got
    ``wanted`` messages on ``counter``."""
    launcher = Launcher(config, log_dir=config.parent / "logs")
    got: list[Any] = []
    monitor: Node | None = None
    try:
        launcher.start(start_delay_s=0.5)
        if on_start is not None:
            on_start(launcher)
        opts = NodeOptions(
            directory=DirectoryOptions(endpoint=launcher.directory_endpoint), status_period_s=0
        )
        monitor = Node("monitor", opts)
        monitor.subscribe("counter", got.append, MessageKind.POSE2D)
        monitor.start()
        deadline = time.monotonic() + 90
        while len(got) < wanted:
            launcher.poll()
            exited = [e for e in launcher.events if e.what == "exited"]
            logs = sorted((config.parent / "logs").glob("*.log"))
            assert not exited, f"{exited}: " + "".join(p.read_text() for p in logs)
            assert time.monotonic() < deadline, f"{len(got)} messages; {launcher.events}"
            time.sleep(0.05)
    finally:
        if monitor is not None:
            monitor.close()
        launcher.stop()
    return launcher, got


def check_counter(launcher: Launcher, got: list[Any]) -> None:
    for m in got:
        count = (m.stamp_ns - launcher.start_ns) / PERIOD_NS
        assert count == round(count) >= 0
        assert m.values[0] == pytest.approx(STEP_M * round(count), abs=1e-12)
        assert m.source_id == "counter"
    stamps = [m.stamp_ns for m in got]
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)


@pytest.mark.integration
def test_entry_point_driver_runs_under_vind_run(
    files: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    site = tmp_path / "site"
    site.mkdir()
    install(files, site)
    config = tmp_path / "counter.yaml"
    config.write_text(
        files["counter.yaml"] + f'directory: {{endpoint: "tcp://127.0.0.1:{free_port()}"}}\n'
    )
    # installed for the node processes only: this process never imports the plugin
    monkeypatch.setenv("PYTHONPATH", str(site))
    launcher, got = run_and_receive(config, 10)
    check_counter(launcher, got)
    assert "toy_driver" not in sys.modules


@pytest.mark.integration
def test_module_callable_driver_runs_under_vind_run(
    files: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh_registry: None
) -> None:
    # the module alone, on this process's sys.path: the launcher hands it to its children
    site = tmp_path / "plain"
    site.mkdir()
    (site / "toy_driver.py").write_text(files["toy_driver.py"])
    monkeypatch.syspath_prepend(str(site))
    monkeypatch.delenv("PYTHONPATH", raising=False)
    assert str(site) in child_environment()["PYTHONPATH"].split(os.pathsep)
    text = files["counter.yaml"].replace("kind: counter", 'kind: "toy_driver:counter_driver"')
    assert "toy_driver:counter_driver" in text
    config = tmp_path / "callable.yaml"
    config.write_text(text + f'directory: {{endpoint: "tcp://127.0.0.1:{free_port()}"}}\n')
    launcher, got = run_and_receive(config, 10)
    check_counter(launcher, got)


def test_registry_lists_the_entry_point_and_checks_options(
    files: dict[str, str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh_registry: None
) -> None:
    site = tmp_path / "site"
    site.mkdir()
    install(files, site)
    monkeypatch.syspath_prepend(str(site))
    drivers.refresh_entry_points()
    specs = drivers.driver_specs()
    assert {"sim", "replay", "counter"} <= set(specs)
    assert specs["counter"].description == "a counter published as 2-D positions (a toy)"
    assert drivers.driver_spec("toy_driver:COUNTER") is specs["counter"]
    # vind run --help lists it, from the registry
    from vind.cli.main import build_parser

    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    page = " ".join(commands.choices["run"].format_help().split())
    assert "Driver kinds: counter: a counter published as 2-D positions (a toy); external: " in page
    cfg = load_config_text(files["counter.yaml"], "counter.yaml")
    bad = load_config_text(files["counter.yaml"].replace("step_m: 0.5", "stepm: 0.5"), "b.yaml")
    with pytest.raises(ConfigError, match=r"takes no option 'stepm'; its options: count, step_m"):
        drivers.make_driver(None, bad, bad.sensor("counter"), 0)
    unknown = files["counter.yaml"].replace("kind: counter", "kind: countr")
    ucfg = load_config_text(unknown, "u.yaml")
    with pytest.raises(ConfigError, match=r"no driver 'countr'.*counter \(a counter.*replay.*sim"):
        drivers.make_driver(None, ucfg, ucfg.sensor("counter"), 0)
    # the driver in this process, on inproc transport
    with InprocSystem(status_period_s=0) as system:
        node = system.node("counter")
        got: list[Any] = []
        sub = system.node("listener").subscribe("counter", got.append, MessageKind.POSE2D)
        start = node.clock.now_ns()
        driver = drivers.make_driver(node, cfg, cfg.sensor("counter"), start)
        system.spin_until(lambda: len(sub.publishers) > 0)
        assert driver.poll(start + 4 * PERIOD_NS) == 5
        system.spin_until(lambda: len(got) == 5)
        np.testing.assert_array_equal([m.values[0] for m in got], STEP_M * np.arange(5))


def test_module_callable_errors(fresh_registry: None) -> None:
    with pytest.raises(ConfigError, match=r"x.driver.kind: cannot import 'no_such_module_x'"):
        drivers.driver_spec("no_such_module_x:f", where="x.driver.kind")
    with pytest.raises(ConfigError, match=r"module 'vind.node.drivers' has no 'NOPE'"):
        drivers.driver_spec("vind.node.drivers:NOPE")
    with pytest.raises(ConfigError, match=r"neither a DriverSpec nor a driver factory"):
        drivers.driver_spec("vind.node.drivers:ENTRY_POINT_GROUP")
    assert drivers.driver_spec("vind.node.drivers:SIM") is drivers.SIM
    with pytest.raises(TypeError, match="expected a DriverSpec"):
        drivers.register_driver("sim")  # type: ignore[arg-type]
