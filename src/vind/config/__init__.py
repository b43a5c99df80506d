"""Configuration: human-readable YAML (topology + parameters) -> frozen, validated objects.

A file has two parts: the **topology** (sensors, the messages they publish, their hosts and
nodes, the filters consuming them) and the **parameters** of each sensor and filter, plus a few
system-wide sections (directory, transport, security, hosts). ``extends`` merges base files
under a file. See ``docs/configuration.md``.

Example::

    from vind.config import load_config

    config = load_config("examples/config/robot_base.yaml")
    imu = config.sensor("imu0")
    imu.mask, imu.covariance(), imu.T_body_sensor()
    config.sensors_for_filter("ekf")

Every problem of a file is reported at once, each as
``file:line:col: key.path: expected ..., got ...`` (:class:`vind.errors.ConfigError` holds them
in ``problems``).

The YAML toolkit behind the loader is public, for other configuration files of Vind (the
calibration's builds on it): :mod:`vind.config.source` (YAML with the position of every value,
``extends``, problems sorted by file position, :func:`~vind.config.source.config_error`),
:mod:`vind.config.text` (key paths, values and suggestions in problem messages) and
:mod:`vind.config.fields` (strict scalar types, name patterns, the base model).
"""

from vind.config.frozen import FrozenDict
from vind.config.layouts import (
    IMU_STREAMS,
    MESSAGE_COMPONENTS,
    MOTION_MODELS,
    MotionModelLayout,
    components,
    mask_from_names,
    names_from_mask,
    state_layout,
)
from vind.config.loader import (
    check_config,
    load_config,
    load_config_text,
    resolve_config,
    try_load_config,
)
from vind.config.options import OptionDoc, describe_options, dump_yaml, example_yaml
from vind.config.schema import (
    CovarianceSpec,
    DriverConfig,
    Extrinsic,
    FilterParams,
    FilterTopology,
    Frames,
    ImuNoise,
    Parameters,
    ProducerOptions,
    SensorParams,
    SensorTopology,
    Topology,
    UkfParams,
    VindConfig,
)
from vind.config.system import (
    DirectoryConfig,
    HostConfig,
    SecurityConfig,
    SystemConfig,
    TransportConfig,
)
from vind.config.views import Filter, NodeSpec, Sensor, Stream

__all__ = [
    "IMU_STREAMS",
    "MESSAGE_COMPONENTS",
    "MOTION_MODELS",
    "CovarianceSpec",
    "DirectoryConfig",
    "DriverConfig",
    "Extrinsic",
    "Filter",
    "FilterParams",
    "FilterTopology",
    "Frames",
    "FrozenDict",
    "HostConfig",
    "ImuNoise",
    "MotionModelLayout",
    "NodeSpec",
    "OptionDoc",
    "Parameters",
    "ProducerOptions",
    "SecurityConfig",
    "Sensor",
    "SensorParams",
    "SensorTopology",
    "Stream",
    "SystemConfig",
    "Topology",
    "TransportConfig",
    "UkfParams",
    "VindConfig",
    "check_config",
    "components",
    "describe_options",
    "dump_yaml",
    "example_yaml",
    "load_config",
    "load_config_text",
    "mask_from_names",
    "names_from_mask",
    "resolve_config",
    "state_layout",
    "try_load_config",
]
