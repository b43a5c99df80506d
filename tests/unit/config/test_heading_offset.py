"""A pose sensor's heading offset in a configuration: where it applies, and the state it adds."""

from __future__ import annotations

import math

import pytest

from vind.config import load_config_text
from vind.errors import ConfigError
from vind.fusion.plan import build_fusion

BASE = """\
topology:
  sensors:
    ahrs: {message: Pose3D, consumers: {f: measurement}}
    odom: {message: Twist3D, consumers: {f: measurement}}
  filters:
    f: {}
parameters:
  sensors:
    ahrs:
      rate_hz: 50
      driver: {kind: sim}
      mask: [roll, pitch, yaw]
      noise: {diagonal: [0.01, 0.01, 0.01]}
      heading_offset: {estimate: true, yaw_deg: 90.0, sigma_deg: 30.0}
    odom:
      rate_hz: 10
      driver: {kind: sim}
      mask: [vx, vy, vz]
      noise: {diagonal: [0.01, 0.01, 0.01]}
  filters:
    f: {motion_model: omni3d, process_noise: {scalar_identity: 0.01}}
"""


def test_an_estimated_offset_is_a_state_with_its_prior() -> None:
    plan = build_fusion(load_config_text(BASE, "robot.yaml"), "f")
    mm = plan.core.motion_model
    assert mm.state_names[-1] == "ahrs.yaw_offset"
    x0, P0 = plan.core.belief
    assert x0[-1] == pytest.approx(math.pi / 2)
    assert P0[-1, -1] == pytest.approx(math.radians(30.0) ** 2)


def test_heading_offset_applies_to_orientations_only() -> None:
    text = BASE.replace(
        "      mask: [vx, vy, vz]\n",
        "      mask: [vx, vy, vz]\n      heading_offset: {yaw_deg: 10.0}\n",
    )
    with pytest.raises(ConfigError) as err:
        load_config_text(text, "robot.yaml")
    assert (
        "robot.yaml:19:7: parameters.sensors.odom.heading_offset: expected no heading_offset: it "
        "applies to the orientation of Pose2D and Pose3D sensors, got message Twist3D"
    ) in str(err.value)
    text = BASE.replace("mask: [roll, pitch, yaw]", "mask: [x, y, z]")
    with pytest.raises(ConfigError, match=r"ahrs.heading_offset: expected a mask with an orient"):
        load_config_text(text, "robot.yaml")


def test_magnetic_declination_adds_to_the_offset_as_navsat_transform_adds_it() -> None:
    """world yaw = sensor yaw + yaw_offset + declination: yaw_deg 80 with a declination of 10
    is the filter of yaw_deg 90, fixed or as the estimate's prior."""
    split = BASE.replace("yaw_deg: 90.0,", "yaw_deg: 80.0, magnetic_declination_deg: 10.0,")
    for estimate in (True, False):
        whole, parts = (
            (BASE, split)
            if estimate
            else (BASE.replace("estimate: true, ", ""), split.replace("estimate: true, ", ""))
        )
        a = build_fusion(load_config_text(whole, "robot.yaml"), "f").core
        b = build_fusion(load_config_text(parts, "robot.yaml"), "f").core
        assert a.belief.x.tobytes() == b.belief.x.tobytes()
        assert a.belief.P.tobytes() == b.belief.P.tobytes()
        (ma,) = [m.model for m in a.measurements if m.sensor == "ahrs"]
        (mb,) = [m.model for m in b.measurements if m.sensor == "ahrs"]
        assert ma.yaw_offset_rad == mb.yaw_offset_rad == math.radians(90.0)
    with pytest.raises(ConfigError, match=r"magnetic_declination_deg"):
        load_config_text(
            split.replace("magnetic_declination_deg: 10.0", "magnetic_declination_deg: east"),
            "robot.yaml",
        )
