"""use_message_covariance: a sensor fused with its messages' own covariances."""

from __future__ import annotations

import pytest

from vind.config import load_config_text
from vind.errors import ConfigError

BASE = """\
version: 1
topology:
  sensors:
    odom: {message: Twist2D, consumers: {f: measurement}}
  filters:
    f: {}
parameters:
  sensors:
    odom:
      rate_hz: 10
      driver: {kind: replay}
      use_message_covariance: true
{extra}
  filters:
    f:
      motion_model: cv2d
      process_noise: {diagonal: [1, 1, 1, 1, 1, 1]}
"""


def test_no_noise_needed() -> None:
    cfg = load_config_text(BASE.replace("{extra}\n", ""), "a.yaml")
    s = cfg.sensor("odom")
    assert s.params.use_message_covariance
    assert s.covariance().shape == (3, 3) and not s.covariance().any()


def test_noise_and_message_covariance_conflict() -> None:
    text = BASE.replace("{extra}", "      noise: {diagonal: [1, 1, 1]}")
    with pytest.raises(ConfigError) as exc:
        load_config_text(text, "a.yaml")
    assert exc.value.problems == [
        "a.yaml:13:7: parameters.sensors.odom.noise: expected no noise: use_message_covariance "
        "is true, so each message's own covariance is used"
    ]
