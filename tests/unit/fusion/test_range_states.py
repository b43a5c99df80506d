"""Range scale and bias estimated online as filter states: a simulated robot whose radio reads
r = 1.05 d + 0.3 m (+ noise) recovers both, with a consistent covariance, in the EKF and UKF."""

from __future__ import annotations

import math

import numpy as np
import pytest

from vind.config import load_config_text
from vind.errors import ConfigError
from vind.filters import ExtendedKalmanFilter, UnscentedKalmanFilter
from vind.fusion import FusionCore, MeasurementStream, RangeReading, RangeStream
from vind.fusion.plan import build_fusion
from vind.interop import RangeBatch
from vind.models import Augmented, RangeMeasurement, Twist2DMeasurement, Unicycle2D
from vind.msg import MessageBatch, MessageKind

MS = 1_000_000
SCALE, BIAS = 1.05, 0.3
SIGMA_R = 0.1
BEACONS = {1: (-30.0, -30.0), 2: (30.0, -30.0), 3: (30.0, 30.0), 4: (-30.0, 30.0)}
CAL = ("radio.range_scale", "radio.range_bias_m")


def _core(flt: object, x0: list[float], p_sigma: float, huber: bool = False) -> FusionCore:
    mm = Augmented(Unicycle2D(Qc=[1e-4, 1e-4, 1e-4, 1e-2, 1e-2]), CAL, [0.0, 0.0], [1.0, 0.0])
    models = {
        b: RangeMeasurement(mm, [*p, 0.0], scale_state=CAL[0], bias_state=CAL[1])
        for b, p in BEACONS.items()
    }
    return FusionCore(
        flt,  # type: ignore[arg-type]
        mm,
        [*x0, 1.0, 0.0],  # no calibration: scale 1, bias 0
        [p_sigma**2, p_sigma**2, 0.01, 0.01, 0.01, 0.1**2, 0.5**2],
        measurements=[MeasurementStream("odom", "odom", Twist2DMeasurement(mm))],
        ranges=[RangeStream("radio", "radio", models, SIGMA_R**2, nis_gate=9.0, huber=huber)],
    )


def _simulate(
    seed: int, moving: bool, duration_s: float = 300.0
) -> tuple[list[float], list[tuple[str, MessageBatch | RangeBatch]]]:
    """A robot on a circle of radius 15 m at 1 m/s (or standing at (5, -8)); odometry at 5 Hz,
    ranges to the four beacons in turn at 4 Hz."""
    rng = np.random.default_rng(seed)
    v, w = (1.0, 1.0 / 15.0) if moving else (0.0, 0.0)
    x0 = [15.0, 0.0, math.pi / 2, v, w] if moving else [5.0, -8.0, 0.3, 0.0, 0.0]

    def pose(t: float) -> tuple[float, float]:
        if not moving:
            return x0[0], x0[1]
        return 15.0 * math.cos(w * t), 15.0 * math.sin(w * t)

    t_r = np.arange(0.25, duration_s, 0.25)
    beacon = 1 + np.arange(t_r.size) % 4
    d = np.array([math.dist(pose(t), BEACONS[int(b)]) for t, b in zip(t_r, beacon, strict=True)])
    r = SCALE * d + BIAS + rng.normal(0.0, SIGMA_R, t_r.size)
    r[::97] += 25.0  # multipath outliers
    ranges = RangeBatch.build(
        (t_r * 1e9).astype(np.int64), r, np.full(t_r.size, SIGMA_R**2), beacon, BEACONS
    )
    t_o = np.arange(0.2, duration_s, 0.2)
    vals = np.column_stack(
        [
            v + rng.normal(0.0, 0.02, t_o.size),
            rng.normal(0.0, 0.02, t_o.size),
            w + rng.normal(0.0, 0.01, t_o.size),
        ]
    )
    odom = MessageBatch.build(
        MessageKind.TWIST2D, (t_o * 1e9).astype(np.int64), vals, np.diag([4e-4, 4e-4, 1e-4])
    )
    return x0, [("odom", odom), ("radio", ranges)]


@pytest.mark.parametrize(
    "flt", [ExtendedKalmanFilter(), UnscentedKalmanFilter()], ids=["ekf", "ukf"]
)
@pytest.mark.parametrize("moving", [True, False], ids=["moving", "standing"])
def test_scale_and_bias_are_recovered_consistently(flt: object, moving: bool) -> None:
    errors, nees = [], []
    for seed in range(8):
        x0, streams = _simulate(seed, moving)
        core = _core(flt, x0, p_sigma=0.5)
        assert core.run_sequence(streams, output_period_ns=10**9, predict_to_now=False)
        x, P = core.belief
        e = x[5:7] - [SCALE, BIAS]
        errors.append(e)
        nees.append(float(e @ np.linalg.solve(P[5:7, 5:7], e)))
        st = core.stats["radio"]
        assert st.gated >= st.received // 97 - 1  # the outliers, and little else
        assert st.gated <= st.received // 97 + 12  # + χ²(1) > 9 by chance (0.3 %)
    err = np.abs(np.array(errors))
    # moving (ranges over 15-60 m from ever-changing places): recovered within 0.3 % in scale
    # and 10 cm in bias (truth 1.05, 0.3 m; measured max 0.08 % and 3 cm, σ 0.09 % and 3.6 cm).
    # Standing, only four distances constrain position, scale and bias together: the bias is
    # weakly observable (σ ≈ 0.24 m), so the bound is the consistency one and a coarse 3 %, 1 m.
    tol = (0.003, 0.1) if moving else (0.03, 1.0)
    assert err[:, 0].max() < tol[0], err[:, 0]
    assert err[:, 1].max() < tol[1], err[:, 1]
    # consistency: the NEES of (scale, bias) is χ²(2), mean 2; 8 runs: a loose plausible band
    assert 0.3 < np.mean(nees) < 6.0, nees


def test_huber_downweights_instead_of_rejecting() -> None:
    x0, streams = _simulate(1, True, duration_s=120.0)
    hard = _core(ExtendedKalmanFilter(), x0, 0.5)
    soft = _core(ExtendedKalmanFilter(), x0, 0.5, huber=True)
    for core in (hard, soft):
        assert core.run_sequence(streams, output_period_ns=10**9, predict_to_now=False)
    sh, ss = hard.stats["radio"], soft.stats["radio"]
    assert sh.gated > 0 and sh.downweighted == 0
    assert ss.gated == 0 and ss.downweighted >= sh.gated
    assert ss.applied == ss.received
    # the outliers pull a little, but the calibration still holds
    assert abs(soft.belief.x[5] - SCALE) < 0.01 and abs(soft.belief.x[6] - BIAS) < 0.2


def test_huber_weight_is_exact() -> None:
    """A reading beyond the gate is fused with R' = R + (√(NIS/gate) − 1) S."""
    mm = Augmented(Unicycle2D(), CAL, [0.0, 0.0], [1.0, 0.0])
    model = RangeMeasurement(mm, [10.0, 0.0, 0.0], scale_state=CAL[0], bias_state=CAL[1])
    x0 = [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0]
    P0 = [0.01, 0.01, 0.01, 0.01, 0.01, 1e-4, 1e-2]
    stream = RangeStream("radio", "radio", {1: model}, 0.01, nis_gate=4.0, huber=True)
    core = FusionCore(ExtendedKalmanFilter(), mm, x0, P0, ranges=[stream])
    core.push("radio", RangeReading(0, 12.0, math.nan, 1))
    flt = ExtendedKalmanFilter()
    prior = core._initial.belief
    first = flt.update(prior, model, [12.0], [[0.01]], nis_gate=4.0)
    assert first.gated and first.nis > 4.0
    R2 = 0.01 + (math.sqrt(first.nis / 4.0) - 1.0) * float(first.S[0, 0])
    ref = flt.update(prior, model, [12.0], [[R2]])
    assert np.array_equal(core.belief.x, ref.belief.x)
    assert float(ref.S[0, 0]) == pytest.approx(math.sqrt(first.nis / 4.0) * float(first.S[0, 0]))
    assert core.stats["radio"].downweighted == 1 and core.stats["radio"].applied == 1


def test_stream_misuse() -> None:
    mm = Augmented(Unicycle2D(), CAL, [0.0, 0.0], [1.0, 0.0])
    est = RangeMeasurement(mm, [1.0, 0.0, 0.0], scale_state=CAL[0])
    plain = RangeMeasurement(mm, [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="must not correct the readings too"):
        RangeStream("radio", "radio", {1: est}, 0.01, scale=1.07)
    with pytest.raises(ValueError, match="either every beacon"):
        RangeStream("radio", "radio", {1: est, 2: plain}, 0.01)
    with pytest.raises(ValueError, match="needs a NIS gate"):
        RangeStream("radio", "radio", {1: est}, 0.01, huber=True)


_CONFIG = """
version: 1
system: {name: cal}
topology:
  sensors:
    odometry: {message: Twist2D, consumers: {ekf: measurement}}
    radio: {message: Range, consumers: {ekf: measurement}}
  filters:
    ekf: {}
parameters:
  sensors:
    odometry:
      rate_hz: 5
      driver: {kind: replay}
      noise: {std: [0.05, 0.05, 0.02]}
    radio:
      rate_hz: 2
      driver: {kind: replay}
      noise: {std: [0.5]}
      producer_options: {beacons: {"1": [0.0, 0.0], "2": [10.0, 0.0]}}
      range_model: RANGE_MODEL
      GATE
  filters:
    ekf:
      type: ekf
      motion_model: unicycle2d
      process_noise: {diagonal: [0.001, 0.001, 0.001, 0.1, 0.05]}
      initial_state: {x: 1.0, y: 2.0}
      initial_covariance: {diagonal: [0.01, 0.02, 0.03, 0.04, 0.05]}
"""


def _config(range_model: str, gate: str = "mahalanobis_threshold: 9.0") -> str:
    return _CONFIG.replace("RANGE_MODEL", range_model).replace("GATE", gate)


def test_config_builds_the_augmented_filter() -> None:
    rm = (
        "{estimate_scale: true, estimate_bias: true, scale: 1.02, bias_m: 0.1, scale_sigma: 0.05,"
        " bias_sigma_m: 0.3, scale_random_walk: 1e-4, bias_random_walk_m: 1e-3, robust: huber}"
    )
    plan = build_fusion(load_config_text(_config(rm)), "ekf")
    core = plan.core
    mm = core.motion_model
    assert isinstance(mm, Augmented)
    assert mm.state_names[-2:] == CAL
    np.testing.assert_array_equal(mm.random_walk, [1e-4, 1e-3])
    x0, P0 = core.belief
    np.testing.assert_array_equal(x0, [1.0, 2.0, 0.0, 0.0, 0.0, 1.02, 0.1])
    np.testing.assert_allclose(np.diag(P0), [0.01, 0.02, 0.03, 0.04, 0.05, 0.05**2, 0.3**2])
    (radio,) = core.ranges
    assert radio.huber and (radio.scale, radio.bias_m) == (1.0, 0.0)
    model = radio.models[1]
    assert isinstance(model, RangeMeasurement)
    assert (model.scale_state, model.bias_state) == CAL
    assert all(m.model.motion_model is mm for m in core.measurements)
    # only the bias: one state, the fixed scale in the model
    core = build_fusion(load_config_text(_config("{scale: 1.07, estimate_bias: true}")), "ekf").core
    assert core.motion_model.state_names[-1] == "radio.range_bias_m"
    assert core.motion_model.dim_x == 6
    m1 = core.ranges[0].models[1]
    assert isinstance(m1, RangeMeasurement) and m1.scale == 1.07 and m1.scale_state is None
    # nothing estimated: the plain model and the stream's correction, as before
    core = build_fusion(load_config_text(_config("{scale: 1.07, bias_m: 0.2}")), "ekf").core
    assert isinstance(core.motion_model, Unicycle2D)
    assert (core.ranges[0].scale, core.ranges[0].bias_m) == (1.07, 0.2)


@pytest.mark.parametrize(
    ("range_model", "gate", "problem"),
    [
        ("{robust: huber}", "", "huber down-weights the ranges beyond mahalanobis_threshold"),
        ("{robust: soft}", "mahalanobis_threshold: 9.0", "robust"),
        ("{estimate_scale: 1}", "", "estimate_scale"),
        ("{estimate_bias: true, bias_sigma_m: 0.0}", "", "bias_sigma_m"),
        ("{estimate_scale: true, scale_random_walk: -1.0}", "", "scale_random_walk"),
        ("{estimate_scale: true, scale_sigma: -0.1}", "", "scale_sigma"),
    ],
)
def test_config_errors(range_model: str, gate: str, problem: str) -> None:
    with pytest.raises(ConfigError, match=problem) as info:
        load_config_text(_config(range_model, gate))
    assert ":" in str(info.value).split()[0]  # file:line:col first
