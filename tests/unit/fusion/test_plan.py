"""Configuration → fusion core: what a configured sensor fuses."""

from __future__ import annotations

from pathlib import Path

import pytest

from vind.config import load_config_text
from vind.errors import ConfigError
from vind.fusion.plan import build_fusion
from vind.layouts import MESSAGE_LAYOUTS, OUT_OF_PLANE_COMPONENTS

BAG2 = Path(__file__).resolve().parents[3] / "examples" / "robot_localization" / "bag2_ekf.yaml"


def _fused(two_d: bool, text: str | None = None) -> dict[str, set[str]]:
    """Per measurement stream, the components its model fuses."""
    text = text or BAG2.read_text(encoding="utf-8")
    text = text.replace("two_d: false", f"two_d: {'true' if two_d else 'false'}")
    cfg = load_config_text(text, "bag2.yaml")
    core = build_fusion(cfg, "jackal").core
    out = {}
    for s in core.measurements:
        assert s.model.message is not None
        comps = MESSAGE_LAYOUTS[s.model.message].components
        out[s.name] = {c for i, c in enumerate(comps) if (s.model.mask >> i) & 1}
    return out


def test_two_d_drops_the_out_of_plane_components_as_robot_localization() -> None:
    full, planar = _fused(False), _fused(True)
    assert full["imu_orientation"] == {"roll", "pitch", "yaw"}
    assert planar["imu_orientation"] == {"yaw"}
    assert planar["imu/gyro"] == {"yaw_rate"} and planar["imu/accel"] == {"ax", "ay"}
    assert planar["odom"] == {"vx", "vy", "yaw_rate"}
    for name, comps in full.items():
        assert planar[name] == comps - OUT_OF_PLANE_COMPONENTS, name


def test_two_d_with_nothing_left_to_fuse_names_the_sensor() -> None:
    text = BAG2.read_text(encoding="utf-8").replace(
        "mask: [roll, pitch, yaw]", "mask: [roll, pitch]"
    )
    with pytest.raises(ConfigError, match=r"imu_orientation: two_d drops every component"):
        _fused(True, text)


def test_a_recorded_stream_read_twice_by_one_filter_is_refused() -> None:
    from pathlib import Path

    from vind.config import load_config_text
    from vind.errors import ConfigError
    from vind.fusion.plan import build_fusion, fused_twice

    base = Path(__file__).resolve().parents[3] / "examples" / "robot_localization"
    twice = f"""\
extends: {base / "bag2_ekf.yaml"}
topology:
  sensors:
    odom2: {{message: Twist3D, consumers: {{jackal: measurement}}}}
parameters:
  sensors:
    odom2:
      rate_hz: 50
      driver: {{kind: replay, options: {{topic: /jackal_velocity_controller/odom, part: twist}}}}
      mask: [%s]
      use_message_covariance: true
"""
    cfg = load_config_text(twice % "vx, vy", str(base / "twice.yaml"))
    ((path, message),) = fused_twice(cfg)
    assert path == ("parameters", "sensors", "odom2", "driver")
    assert message.startswith(
        "filter jackal: odom and odom2 both read /jackal_velocity_controller/odom#twist and "
        "use vx, vy of it"
    )
    with pytest.raises(ConfigError, match="filters.jackal: odom and odom2 both read"):
        build_fusion(cfg, "jackal")
    # a component the other does not use: not fused twice
    disjoint = load_config_text(twice % "roll_rate", str(base / "twice.yaml"))
    assert fused_twice(disjoint) == []
    build_fusion(disjoint, "jackal")
