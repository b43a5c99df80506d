"""The driver registry: specs, option checks, entry points (real dist-infos), built-in kinds."""

from __future__ import annotations

import logging
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from vind.config import VindConfig, load_config_text
from vind.errors import ConfigError
from vind.msg import MessageKind, sensor_message
from vind.node import drivers
from vind.node.drivers import (
    REPLAY,
    SIM,
    DriverParameter,
    DriverSpec,
    PacedDriver,
    attach_drivers,
    driver_spec,
    driver_specs,
    make_driver,
)
from vind.node.inproc import InprocSystem

CONFIG = """\
version: 1
topology:
  sensors:
    pose: {message: Pose2D}
parameters:
  sensors:
    pose:
      rate_hz: 10
      driver: {kind: %s, options: %s}
      noise: {std: [0.1, 0.1, 0.1]}
"""


def _cfg(kind: str, options: str = "{}") -> VindConfig:
    return load_config_text(CONFIG % (kind, options), "d.yaml")


@pytest.fixture
def fresh() -> Iterator[None]:
    drivers.refresh_entry_points()
    yield
    drivers.refresh_entry_points()
    for name in ("broken_plugin", "wrong_plugin"):
        sys.modules.pop(name, None)


def _dist(site: Path, name: str, entry: str, module: str) -> None:
    (site / f"{name}.py").write_text(module)
    info = site / f"{name}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(f"[vind.drivers]\n{entry}\n")


def test_built_in_kinds_describe_themselves() -> None:
    specs = driver_specs()
    assert specs["sim"] is SIM and specs["replay"] is REPLAY
    assert [p.name for p in REPLAY.parameters or ()] == ["file", "topic", "part", "rate"]
    text = SIM.describe()
    assert text.startswith("sim: a sensor of a vind.sim scenario")
    assert "  duration_s: the simulated run's length [s] (default 120.0)" in text


def test_options_are_checked_against_the_spec() -> None:
    cfg = _cfg("replay", "{file: x.bag, speed: 2}")
    with pytest.raises(ConfigError, match=r"sensors.pose.driver.options: driver 'replay' takes no"):
        make_driver(None, cfg, cfg.sensor("pose"), 0)
    spec = DriverSpec(
        "k", "a kind", (DriverParameter("port", "the port", required=True),), SIM.factory
    )
    with pytest.raises(ConfigError, match=r"sensors.s.driver.options.port: required by driver 'k'"):
        spec.check_options("s", {})
    spec.check_options("s", {"port": "/dev/null"})
    DriverSpec("free", "free-form", None, SIM.factory).check_options("s", {"anything": 1})


def test_unknown_kind_lists_the_registered_kinds() -> None:
    cfg = _cfg("nope")
    with pytest.raises(ConfigError) as err:
        make_driver(None, cfg, cfg.sensor("pose"), 0)
    text = str(err.value)
    assert text.startswith("sensors.pose.driver.kind: no driver 'nope' on this machine")
    assert "replay (a recorded stream published at rate x real time); sim (" in text
    assert "module:callable" in text and "vind.drivers" in text


def test_register_driver_in_process() -> None:
    spec = DriverSpec("mine", "mine", (), SIM.factory)
    drivers.register_driver(spec)
    try:
        assert driver_spec("mine") is spec and driver_specs()["mine"] is spec
    finally:
        drivers._REGISTERED.pop("mine")
    with pytest.raises(ValueError, match="a kind has no ':'"):
        drivers.register_driver(DriverSpec("a:b", "x", (), SIM.factory))


def test_broken_entry_points_are_reported_not_fatal(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, fresh: None, caplog: pytest.LogCaptureFixture
) -> None:
    _dist(tmp_path, "broken_plugin", "broken = broken_plugin:SPEC", "raise RuntimeError('boom')\n")
    _dist(tmp_path, "wrong_plugin", "wrong = wrong_plugin:SPEC", "SPEC = 42\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    drivers.refresh_entry_points()
    with caplog.at_level(logging.WARNING, logger="vind.node.drivers"):
        specs = driver_specs()
    assert "broken" not in specs and "wrong" not in specs and "sim" in specs
    assert "cannot load: boom" in caplog.text
    with pytest.raises(ConfigError, match=r"entry point broken = broken_plugin:SPEC .*boom"):
        driver_spec("broken")
    with pytest.raises(ConfigError, match=r"expected a DriverSpec named 'wrong', got 42"):
        driver_spec("wrong")


def test_config_accepts_module_callable_kinds_only_when_well_formed() -> None:
    assert _cfg("pkg.mod:make.driver").sensor("pose").params.driver.kind == "pkg.mod:make.driver"
    for bad in ("'pkg.mod:'", "':f'", "'a:b:c'", "'pkg mod:f'"):
        with pytest.raises(ConfigError, match="driver.kind"):
            _cfg(bad)


def test_a_simulated_range_sensor_publishes_range_messages() -> None:
    text = (
        (CONFIG % ("sim", "{sensor: hexamite, duration_s: 3}"))
        .replace("Pose2D", "Range")
        .replace(
            "noise: {std: [0.1, 0.1, 0.1]}",
            "noise: {diagonal: [2.25e-4]}\n"
            "      producer_options: {beacons: {0: [-4, -3, 2.8], 1: [4, -3, 2.8]}}",
        )
    )
    cfg = load_config_text(text, "r.yaml")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("pose")
        got: list[Any] = []
        system.node("listener").subscribe("pose", got.append, MessageKind.RANGE)
        # sim time 0 a minute ahead: building the driver (simulating, compiling) must not make
        # its messages past, which a driver skips
        driver = make_driver(node, cfg, cfg.sensor("pose"), node.clock.now_ns() + 60 * 10**9)
        assert isinstance(driver, PacedDriver)
        pub = driver._pubs["pose"]
        system.spin_until(lambda: pub.subscriber_count() > 0, timeout_s=10)
        sent = driver.poll(node.clock.now_ns() + 120 * 10**9)  # everything due
        system.spin_until(lambda: len(got) == sent, timeout_s=10)
    assert sent >= 25  # 10 Hz × 3 s, one range or more heard each time
    assert {m.kind for m in got} == {MessageKind.RANGE}
    assert {int(m.beacon_id) for m in got} <= {0, 1, 2, 3}
    assert all(0.0 < m.range_m < 10.0 for m in got)


def test_paced_driver_publishes_when_due_and_skips_the_past() -> None:
    cfg = _cfg("replay")
    sensor = cfg.sensor("pose")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("pose")
        got: list[Any] = []
        sub = system.node("listener").subscribe("pose", got.append, MessageKind.POSE2D)
        now = node.clock.now_ns()
        stamps = [now - 10**9, now + 10**6, now + 2 * 10**6, now + 10**9]
        items = [
            ("pose", sensor_message(MessageKind.POSE2D, t, [float(i), 0, 0], np.eye(3)))
            for i, t in enumerate(stamps)
        ]
        driver = PacedDriver(node, sensor, items)
        system.spin_until(lambda: len(sub.publishers) > 0)
        assert driver.poll(now + 2 * 10**6) == 2  # the first item was past when it started
        assert not driver.done
        assert driver.poll(now + 10**9) == 1 and driver.done
        system.spin_until(lambda: len(got) == 3)
        assert [m.values[0] for m in got] == [1.0, 2.0, 3.0]
        attach_drivers(node, [])  # nothing to poll: no timer


def test_a_driver_whose_data_ended_leaves_its_node_degraded() -> None:
    from vind.node.status import HEALTH_DEGRADED, HEALTH_OK

    sensor = _cfg("replay").sensor("pose")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("pose")
        now = node.clock.now_ns()
        items = [("pose", sensor_message(MessageKind.POSE2D, now, [0.0, 0, 0], np.eye(3)))]
        driver = PacedDriver(node, sensor, items)
        assert node.health() == HEALTH_OK
        attach_drivers(node, [driver], period_s=0.001)
        system.spin_until(lambda: driver.done and node.last_error == driver.end_note)
        assert node.health() == HEALTH_DEGRADED
        assert driver.end_note == "pose: no more data (its replay driver ended)"
        # and stays so while it lasts, past the while a passing error degrades a node for
        deadline = time.monotonic() + 2.5
        while time.monotonic() < deadline:
            system.spin_once(0.05)
        assert node.health() == HEALTH_DEGRADED and node.last_error == driver.end_note


def test_a_simulated_run_says_when_it_ends_and_how_to_make_it_longer() -> None:
    cfg = _cfg("sim", "{sensor: optitrack_noisy, duration_s: 2}")
    with InprocSystem(status_period_s=0) as system:
        node = system.node("pose")
        driver = make_driver(node, cfg, cfg.sensor("pose"), node.clock.now_ns())
        assert isinstance(driver, PacedDriver)
        assert driver.end_note == (
            "pose: its simulated run ended at 2 s "
            "(sensors.pose.driver.options.duration_s sets how long it runs)"
        )
