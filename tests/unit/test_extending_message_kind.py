"""docs/extending.md, "Add a message kind", followed step by step on a copy of the source tree.

The toy kind is ``Velocity2D`` (vx, vy, yaw_rate from a ground-speed sensor), measured like a
Twist2D. The recipe's edits are applied to a copy of ``src/``, ``proto/`` and the generator,
the protobuf code is regenerated with the pinned generator, and a fresh interpreter on the copy
sends a message of the new kind through every path of the data layer.
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(
    importlib.util.find_spec("grpc_tools") is None, reason="needs the dev extra (grpcio-tools)"
)


def _edit(path: Path, anchor: str, insert: str, *, before: bool = True) -> None:
    text = path.read_text()
    assert text.count(anchor) == 1, f"{path.name}: the recipe's anchor {anchor!r} moved"
    text = text.replace(anchor, insert + anchor if before else anchor + insert)
    path.write_text(text)


# Step 1: the table: the kind and its layout
KIND_MEMBER = '    VELOCITY2D = "Velocity2D"\n'
LAYOUT = """        MessageKind.VELOCITY2D: _layout(
            MessageKind.VELOCITY2D,
            Quantity.TWIST,
            False,
            ("vx", "vy", "yaw_rate"),
            (_MS, _MS, _RADS),
            ("vx_m_s", "vy_m_s", "yaw_rate_rad_s"),
            "planar ground speed in the body frame",
        ),
"""
# Step 1b: which body quantity predicts each component
KINEMATICS = "        MessageKind.VELOCITY2D: (_LIN, _LIN, _ANG),\n"
# Step 2: the schema
PROTO = """
// Planar ground speed in the body frame: components (vx, vy, yaw_rate) [m/s, m/s, rad/s].
message Velocity2D {
  Header header = 1;
  double vx_m_s = 2;
  double vy_m_s = 3;
  double yaw_rate_rad_s = 4;
  repeated double covariance = 5;  // 9 values, row-major 3x3
  optional uint32 mask = 6;
}
"""
# Step 3: the measurement model (measured like a Twist2D: its kernel)
MEASUREMENT = '''

class Velocity2DMeasurement(Twist2DMeasurement):
    """Velocity2D: z = [vx, vy, yaw_rate] in the sensor frame."""

    message = MessageKind.VELOCITY2D
    components: tuple[str, ...] = _components(message)
    value_size = _value_size(message)
'''
# Step 3b: the configuration's static list of message names
CONFIG_NAMES = ('"Accel3D", "imu"', '"Accel3D", "Velocity2D", "imu"')

CHECK = """
import math

import numpy as np

from vind.config.layouts import MESSAGE_COMPONENTS, mask_from_names
from vind.errors import MessageError
from vind.models import Cv2D, measurement_class
from vind.msg import (
    MessageBatch, MessageKind, decode, decode_rows, encode, from_proto, message_class,
    sensor_message, to_proto,
)

kind = MessageKind.VELOCITY2D
m = sensor_message(kind, 5, [1.0, 2.0, 0.1], np.eye(3) * 0.01, mask=0b011, source_id="gs")
assert decode(kind, encode(m)).equals(m)
assert from_proto(to_proto(m)).equals(m)
assert to_proto(m).vx_m_s == 1.0
rows = decode_rows(kind, [encode(m.with_seq(i)) for i in range(12)])
assert rows.errors == [None] * 12 and rows.seqs == list(range(12))
batch = MessageBatch.build(kind, [3, 1, 2], np.ones((3, 3)), np.eye(3))
assert batch.stamps_ns.tolist() == [1, 2, 3]
assert message_class("vind.v1.Velocity2D").DESCRIPTOR.name == "Velocity2D"
try:
    sensor_message(kind, 5, [math.inf, 0, 0], np.eye(3))
except MessageError as err:
    assert str(err).startswith("Velocity2D.vx_m_s: expected a finite value"), err
else:
    raise AssertionError("an infinite vx was accepted")
assert MESSAGE_COMPONENTS["Velocity2D"] == ("vx", "vy", "yaw_rate")
assert mask_from_names("Velocity2D", ["yaw_rate"]) == 0b100
model = measurement_class(kind)(Cv2D(), mask=0b111)
assert type(model).__name__ == "Velocity2DMeasurement" and model.components[2] == "yaw_rate"
print("recipe ok")
"""


def test_the_recipe_adds_a_kind(tmp_path: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.nbi", "*.nbc")
    shutil.copytree(ROOT / "src", tmp_path / "src", ignore=ignore)
    shutil.copytree(ROOT / "proto", tmp_path / "proto")
    (tmp_path / "scripts").mkdir()
    shutil.copy(ROOT / "scripts" / "gen_proto.py", tmp_path / "scripts")
    src = tmp_path / "src" / "vind"

    # step 1: the table
    _edit(src / "layouts.py", '    RANGE = "Range"\n', KIND_MEMBER, before=False)
    _edit(src / "layouts.py", "    }\n)\n\n\n_POS = ", LAYOUT)
    _edit(src / "layouts.py", "        MessageKind.RANGE: (_POS,),\n", KINEMATICS, before=False)
    # step 2: the schema, regenerated with the pinned generator
    with (tmp_path / "proto" / "vind" / "v1" / "sensor.proto").open("a") as f:
        f.write(PROTO)
    gen = subprocess.run(
        [sys.executable, str(tmp_path / "scripts" / "gen_proto.py")],
        capture_output=True,
        text=True,
        check=False,
        env={"PYTHONPATH": str(tmp_path / "src"), "PATH": ""},
    )
    assert gen.returncode == 0, gen.stdout + gen.stderr
    # step 3: the measurement model, and the configuration's names
    _edit(src / "models" / "measurement.py", "\n\nclass LinearMeasurement(", MEASUREMENT)
    _edit(
        src / "models" / "measurement.py",
        "            RangeMeasurement,\n        )",
        "            Velocity2DMeasurement,\n",
    )
    config = src / "config" / "layouts.py"
    config.write_text(config.read_text().replace(*CONFIG_NAMES))

    run = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(CHECK)],
        capture_output=True,
        text=True,
        check=False,
        cwd=tmp_path,
        env={"PYTHONPATH": str(tmp_path / "src"), "PATH": "", "NUMBA_CACHE_DIR": str(tmp_path)},
    )
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.strip() == "recipe ok"
