"""GNU Octave (Debian's octave + octave-zeromq) with Vind: exported .mat files, a sensor log
written by Octave, and estimates live through ``vind bridge json``.

Run as ``octave-cli --no-history`` (without it every exit prints a spurious error). The .m
functions are those of ``examples/matlab/``; the checks are written here in Octave too.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from tests.support.estimates import STEP_NS, T0_NS, EstimateSource, expected_state
from vind.interop import Recording, open_recording
from vind.interop.matlab import FilterSeries, write_mat
from vind.interop.recording import GnssBatch, RangeBatch
from vind.msg import MessageBatch, MessageKind

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples" / "matlab"
OCTAVE = shutil.which("octave-cli")

pytestmark = [
    pytest.mark.integration,
    pytest.mark.skipif(
        OCTAVE is None, reason="GNU Octave (octave-cli) is not installed: make deps-system"
    ),
]


def _octave(code: str, cwd: Path, timeout_s: float = 60) -> str:
    assert OCTAVE is not None
    r = subprocess.run(
        [OCTAVE, "--no-history", "--quiet", "--eval", f"addpath('{EXAMPLES}'); {code}"],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        cwd=cwd,
        check=False,
    )
    assert r.returncode == 0, f"octave failed ({r.returncode}):\n{r.stdout}\n{r.stderr}"
    return r.stdout


def _recording() -> Recording:
    rng = np.random.default_rng(7)
    n = 50
    t = 1_413_394_881_394_290_944 + np.arange(n, dtype=np.int64) * 5_000_001
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    pose = np.column_stack([rng.normal(size=(n, 3)), q])
    cov = np.broadcast_to(np.diag(np.arange(1.0, 7.0)) * 1e-4, (n, 6, 6)).copy()
    mask = np.full(n, 0b111111)
    mask[3] = 0b000111
    rec = Recording("synthetic")
    rec.streams["vicon0#pose"] = MessageBatch.build(
        MessageKind.POSE3D, t, pose, cov, mask, frame_id="vicon", source_id="vicon0"
    )
    rec.streams["wheel#twist"] = MessageBatch.build(
        MessageKind.TWIST2D, t[:20], rng.normal(size=(20, 3)), np.eye(3) * 0.01, 0b101
    )
    rec.ranges["uwb"] = RangeBatch.build(
        t[:10],
        np.linspace(1, 2, 10),
        np.nan,
        np.array([1, 2] * 5),
        {1: (0.0, 1.0), 2: (3.0, 4.0, 5.0)},
    )
    rec.gnss["/fix"] = GnssBatch(
        t[:5], np.array([[42.0, -71.0, 7.0]] * 5), np.zeros((5, 3, 3)), np.array([0, 1, 1, -1, 2])
    )
    return rec


def test_an_exported_file_loads_in_octave_with_its_shapes_and_values(tmp_path: Path) -> None:
    rec = _recording()
    n = 50
    filt = FilterSeries(
        "ekf",
        rec.streams["vicon0#pose"].stamps_ns,
        rec.streams["vicon0#pose"].values[:, :3],
        rec.streams["vicon0#pose"].values[:, 3:],
        ("px", "py"),
        np.arange(2.0 * n).reshape(n, 2),
        ("px",),
        np.ones((n, 1)),
    )
    mat = write_mat(tmp_path / "x.mat", rec, [filt])
    # scipy reads it back as the same recording (values to the bit)
    back = open_recording(mat)
    for key, b in rec.streams.items():
        c = back.streams[key]
        assert np.array_equal(c.stamps_ns, b.stamps_ns) and np.array_equal(c.values, b.values)
        assert np.array_equal(c.covariance, b.covariance) and np.array_equal(c.mask, b.mask)
    assert back.ranges["uwb"].beacons == {1: (0.0, 1.0), 2: (3.0, 4.0, 5.0)}
    assert np.array_equal(back.gnss["/fix"].status, [0, 1, 1, -1, 2])
    assert scipy.io.loadmat(mat)["vind_format"][0] == "vind-mat-1"
    pose = rec.streams["vicon0#pose"]
    expect = {
        "t_last": float(pose.stamps_ns[-1] / 1e9),
        "stamp_last": int(pose.stamps_ns[-1]),
        "value_23": float(pose.values[2, 3]),
        "cov_455": float(pose.covariance[4, 5, 5]),
    }
    (tmp_path / "expect.json").write_text(json.dumps(expect))
    out = _octave(
        r"""
d = load('x.mat'); e = jsondecode(fileread('expect.json'));
assert(strcmp(d.vind_format, 'vind-mat-1'));
s = d.sensors.vicon0_pose;
assert(strcmp(s.name, 'vicon0#pose') && strcmp(s.kind, 'Pose3D'));
assert(strcmp(s.frame_id, 'vicon'));
assert(isequal(size(s.values), [50 7]) && isequal(size(s.covariance), [50 6 6]));
assert(isequal(size(s.stamps_ns), [50 1]) && isa(s.stamps_ns, 'int64'));
assert(iscell(s.value_names) && isequal(s.value_names, {'x','y','z','qw','qx','qy','qz'}));
assert(iscell(s.components) && numel(s.components) == 6);
assert(s.mask(4) == 7 && s.mask(1) == 63 && isa(s.mask, 'uint32'));
assert(s.values(3, 4) == e.value_23 && s.covariance(5, 6, 6) == e.cov_455);
assert(abs(s.t_s(end) - e.t_last) < 1e-6);
% jsondecode reads the expected stamp as a double: compare within its precision
assert(abs(double(s.stamps_ns(end)) - e.stamp_last) < 1e3);
w = d.sensors.wheel_twist;
assert(isequal(size(w.values), [20 3]) && all(w.mask == 5));
r = d.ranges.uwb;
assert(isequal(r.beacon_ids', [1 2]) && isnan(r.beacon_positions(1, 3)));
assert(r.beacon_positions(2, 3) == 5);
assert(all(isnan(r.variance_m2)) && isequal(size(r.range_m), [10 1]));
g = d.gnss.fix;
assert(strcmp(g.name, '/fix') && isequal(g.status', [0 1 1 -1 2]));
assert(isequal(size(g.covariance_enu), [5 3 3]));
f = d.filters.ekf;
assert(isequal(f.state_names, {'px', 'py'}) && f.state(50, 2) == 99);
assert(isequal(size(f.q_wxyz), [50 4]));
vind_mat_summary('x.mat');
disp('octave checks passed');
""",
        tmp_path,
    )
    assert "octave checks passed" in out
    assert "sensors.vicon0_pose (vicon0#pose): 50 samples" in out
    assert "filters.ekf (ekf): 50 samples" in out


def test_a_sensor_log_written_by_octave_is_read_by_vind(tmp_path: Path) -> None:
    _octave(
        r"""
s.name = 'wheel#twist'; s.kind = 'Twist2D'; s.frame_id = 'base';
s.t_s = (0:0.1:2)'; s.values = [ones(21, 1), zeros(21, 1), 0.1 * (0:20)'];
s.covariance = diag([0.01 0.02 0.001]);
p.name = 'gps'; p.kind = 'Pose3D'; p.stamps_ns = int64(1e9) * int64(1:3)';
p.values = [[1 2 3; 4 5 6; 7 8 9], repmat([1 0 0 0], 3, 1)]; p.mask = uint32([7; 3; 7]);
vind_write_sensor_log('log.mat', {s, p});
""",
        tmp_path,
    )
    rec = open_recording(tmp_path / "log.mat")
    tw = rec.streams["wheel#twist"]
    assert tw.kind is MessageKind.TWIST2D and tw.frame_id == "base" and len(tw) == 21
    np.testing.assert_array_equal(tw.stamps_ns[:3], [0, 100_000_000, 200_000_000])
    assert tw.values[20, 2] == pytest.approx(2.0) and tw.values[5, 0] == 1.0
    np.testing.assert_array_equal(tw.covariance[7].diagonal(), [0.01, 0.02, 0.001])
    assert np.all(tw.mask == 0b111)
    gps = rec.streams["gps"]
    np.testing.assert_array_equal(gps.stamps_ns, [1_000_000_000, 2_000_000_000, 3_000_000_000])
    np.testing.assert_array_equal(gps.mask, [7, 3, 7])
    assert gps.values[2, 1] == 8.0


def test_estimates_reach_octave_through_the_json_bridge(tmp_path: Path) -> None:
    with EstimateSource() as src:
        bridge = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "vind",
                "bridge",
                "json",
                "ekf",
                "--bind",
                "tcp://127.0.0.1:0",
                "--directory",
                src.endpoint,
                "--duration-s",
                "60",
            ],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert bridge.stdout is not None
            line = bridge.stdout.readline()  # "json bridge: ekf -> tcp://127.0.0.1:PORT"
            assert "->" in line, (line, bridge.stderr.read() if bridge.stderr else "")
            endpoint = line.split("->")[1].strip()
            out = _octave(
                f"""
m = vind_json_subscribe('{endpoint}', 'ekf', 20, 20);
for i = 1:numel(m)
  x = m{{i}};
  fprintf('got %d %.17g %.17g %.17g %s\\n', x.seq, x.stamp_s, x.message.state(1), ...
          x.message.state(2), x.message.filter);
end
""",
                tmp_path,
            )
        finally:
            bridge.terminate()
            bridge.communicate(timeout=20)
    rows = [ln.split() for ln in out.splitlines() if ln.startswith("got ")]
    assert len(rows) == 20
    seqs = [int(r[1]) for r in rows]
    assert seqs == sorted(seqs) and len(set(seqs)) == 20
    for r in rows:
        k = int(r[1])
        x, y = expected_state(k)
        assert float(r[2]) == pytest.approx((T0_NS + k * STEP_NS) / 1e9, abs=1e-6)
        assert (float(r[3]), float(r[4])) == (x, y) and r[5] == "ekf"
