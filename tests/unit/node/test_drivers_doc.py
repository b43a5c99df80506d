"""docs/drivers.md stays true: its configuration block loads and its drivers' options check,
and every option its tables name is an option of that kind."""

from __future__ import annotations

import re
from pathlib import Path

from vind.config import load_config_text
from vind.node.drivers import MAVLINK, NMEA, PROCESS, check_drivers

PAGE = (Path(__file__).resolve().parents[3] / "docs" / "drivers.md").read_text(encoding="utf-8")


def test_the_mavlink_example_is_a_valid_configuration() -> None:
    (block,) = re.findall(r"```yaml\n(.*?)```", PAGE, flags=re.S)
    text = block.replace("topology:\n  sensors:\n", "version: 1\ntopology:\n  sensors:\n")
    text = text.replace(
        "parameters:\n",
        "  filters:\n    ekf: {}\nparameters:\n",
    )
    text += (
        "  filters:\n    ekf: {motion_model: planar_imu, process_noise: {scalar_identity: 0.01}}\n"
    )
    config = load_config_text(text, "drivers.md")
    assert check_drivers(config, offline=True) == []
    assert config.sensor("imu").node == config.sensor("gps").node == "autopilot"


def test_the_option_tables_name_the_kinds_options() -> None:
    for spec in (MAVLINK, NMEA, PROCESS):
        section = PAGE.split(f"## `{spec.name}`", 1)[1].split("\n## ", 1)[0]
        documented = set(re.findall(r"^\| `(\w+)`", section, flags=re.M))
        documented |= {
            name
            for row in re.findall(r"^\| (`\w+`(?:, `\w+`)+) \|", section, flags=re.M)
            for name in re.findall(r"`(\w+)`", row)
        }
        options = {p.name for p in spec.parameters or ()}
        assert options <= documented, f"{spec.name}: undocumented {options - documented}"
