"""The calibration's I/O boundary: configuration files, recordings' messages, reports.

The mathematics of :mod:`vind.calibration` works on arrays (:class:`~vind.calibration.SensorSeries`)
and does no I/O; this package is where files, messages and formats meet it:

- :mod:`.schema` and :mod:`.loading`: the ``vind calibrate`` configuration file, read and
  validated with the configuration loader's toolkit (every problem at once, with positions);
- :mod:`.binding`: the configuration bound to a recording -> a
  :class:`~vind.calibration.CalibrationProblem` and its series;
- :mod:`.messages`: series from :class:`~vind.msg.SensorMessage` lists or batches;
- :mod:`.report` and :mod:`.figures`: what ``vind calibrate`` writes (the configuration
  fragment, the JSON sidecar, report.txt and the figures).
"""

from vind.calibration.io.binding import BoundSetup, apply_offset_shifts, bind_setup
from vind.calibration.io.figures import plot_cross_validation, plot_raw_vs_calibrated
from vind.calibration.io.loading import LoadedSetup, load_setup, load_setup_text
from vind.calibration.io.messages import series_from_batch, series_from_messages
from vind.calibration.io.report import (
    RunInfo,
    fragment_yaml,
    report_paths,
    report_text,
    result_paths,
    result_record,
    write_report,
    write_result,
)
from vind.calibration.io.schema import CalibrationSetup, SensorSetup

__all__ = [
    "BoundSetup",
    "CalibrationSetup",
    "LoadedSetup",
    "RunInfo",
    "SensorSetup",
    "apply_offset_shifts",
    "bind_setup",
    "fragment_yaml",
    "load_setup",
    "load_setup_text",
    "plot_cross_validation",
    "plot_raw_vs_calibrated",
    "report_paths",
    "report_text",
    "result_paths",
    "result_record",
    "series_from_batch",
    "series_from_messages",
    "write_report",
    "write_result",
]
