"""Filter estimates as numpy values, and their protobuf form (``vind.v1.Estimate``)."""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from vind.errors import MessageError
from vind.msg.kinds import MessageKind
from vind.msg.message import SensorMessage, _readonly
from vind.msg.validation import check_covariance, check_stamp

__all__ = ["EstimateData", "EstimateFlag", "decode_estimate", "encode_estimate"]


class EstimateFlag(enum.IntFlag):
    """Bits of ``Estimate.status``: the numbers of estimate.proto's ``EstimateFlag`` (written
    here so that the estimate type imports without protobuf; a test holds them equal)."""

    NONE = 0
    INITIALISED = 1
    PREDICTED = 2
    SENSOR_MISSING = 4
    UNOBSERVABLE = 8
    DIVERGED = 16


@dataclass(frozen=True, slots=True, eq=False)
class EstimateData:
    """A filter's belief at ``stamp_ns``.

    Attributes:
        stamp_ns: time of validity [ns].
        frame_id: world frame; ``child_frame_id``: body frame.
        filter: filter name; ``motion_model``: its model name.
        state_names / state: the state vector with its layout, shape (n,).
        covariance_names / covariance: the covariance with its layout, shape (m, m).
        pose / twist / accel: optional views (Pose3D in the world frame, Twist3D and Accel3D in
            the body frame) for tools.
        status: ``EstimateFlag`` bits; missing_sensors: sensors that timed out.
    """

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    filter: str
    motion_model: str
    state_names: tuple[str, ...]
    state: NDArray[np.float64]
    covariance_names: tuple[str, ...]
    covariance: NDArray[np.float64]
    pose: SensorMessage | None = None
    twist: SensorMessage | None = None
    accel: SensorMessage | None = None
    status: EstimateFlag = EstimateFlag.NONE
    missing_sensors: tuple[str, ...] = ()
    measurements_fused: int = 0
    measurements_rejected: int = 0
    seq: int = 0

    @staticmethod
    def build(
        stamp_ns: int,
        state_names: tuple[str, ...],
        state: ArrayLike,
        covariance_names: tuple[str, ...],
        covariance: ArrayLike,
        **kw: object,
    ) -> EstimateData:
        """Validated constructor (shapes, finiteness, symmetry); raises MessageError."""
        x = np.array(state, dtype=np.float64).reshape(-1)
        P = np.array(covariance, dtype=np.float64)
        if x.shape != (len(state_names),):
            raise MessageError(
                f"Estimate.state: expected {len(state_names)} values ({', '.join(state_names)}), "
                f"got {x.shape[0]}"
            )
        m = len(covariance_names)
        if P.size != m * m:
            raise MessageError(f"Estimate.covariance: expected shape ({m}, {m}), got {P.shape}")
        P = P.reshape(m, m)
        est = EstimateData(
            int(stamp_ns),
            str(kw.pop("frame_id", "")),
            str(kw.pop("child_frame_id", "")),
            str(kw.pop("filter", "")),
            str(kw.pop("motion_model", "")),
            tuple(state_names),
            _readonly(x),
            tuple(covariance_names),
            _readonly(P),
            **kw,  # type: ignore[arg-type]
        )
        _validate(est.state.tolist(), est.covariance.reshape(-1).tolist(), est)
        return est


_VIEW_KINDS = (
    ("pose", MessageKind.POSE3D),
    ("twist", MessageKind.TWIST3D),
    ("accel", MessageKind.ACCEL3D),
)


def _validate(state: list[float], cov: list[float], est: EstimateData) -> None:
    check_stamp("Estimate", est.stamp_ns)
    for field, kind in _VIEW_KINDS:
        view: SensorMessage | None = getattr(est, field)
        if view is not None and view.kind is not kind:
            raise MessageError(
                f"Estimate.{field}: expected a {kind.value} view, got {view.kind.value}"
            )
    for i, v in enumerate(state):
        if not math.isfinite(v):
            raise MessageError(
                f"Estimate.state[{i}] ({est.state_names[i]}): expected a finite value, got {v}"
            )
    check_covariance("Estimate", cov, len(est.covariance_names))


def encode_estimate(est: EstimateData) -> bytes:
    """Wire bytes of an estimate."""
    # protobuf is loaded by the codec functions only, so that the estimate type (which the
    # fusion core builds) imports without it
    from vind.msg.proto import to_proto
    from vind.v1 import estimate_pb2, sensor_pb2

    pb = estimate_pb2.Estimate()
    h = pb.header
    h.stamp_ns = est.stamp_ns
    h.frame_id = est.frame_id
    h.source_id = est.filter
    h.seq = est.seq
    pb.child_frame_id = est.child_frame_id
    pb.filter = est.filter
    pb.motion_model = est.motion_model
    pb.state_names.extend(est.state_names)
    pb.state.extend(est.state.tolist())
    pb.covariance_names.extend(est.covariance_names)
    pb.covariance.extend(est.covariance.reshape(-1).tolist())
    if est.pose is not None:
        pb.pose.CopyFrom(cast(sensor_pb2.Pose3D, to_proto(est.pose)))
    if est.twist is not None:
        pb.twist.CopyFrom(cast(sensor_pb2.Twist3D, to_proto(est.twist)))
    if est.accel is not None:
        pb.accel.CopyFrom(cast(sensor_pb2.Accel3D, to_proto(est.accel)))
    pb.status = int(est.status)
    pb.missing_sensors.extend(est.missing_sensors)
    pb.measurements_fused = est.measurements_fused
    pb.measurements_rejected = est.measurements_rejected
    return pb.SerializeToString()


def decode_estimate(payload: bytes) -> EstimateData:
    """Parse and validate an ``Estimate``; raises MessageError."""
    from google.protobuf.message import DecodeError

    from vind.msg.proto import from_proto
    from vind.v1 import estimate_pb2, sensor_pb2

    pb = estimate_pb2.Estimate()
    try:
        pb.ParseFromString(payload)
    except DecodeError as err:
        raise MessageError(f"Estimate: cannot parse {len(payload)} bytes: {err}") from err
    names = tuple(pb.state_names)
    cov_names = tuple(pb.covariance_names)
    if len(pb.state) != len(names):
        raise MessageError(
            f"Estimate.state: expected {len(names)} values (one per state name), "
            f"got {len(pb.state)}"
        )

    def view(field: str) -> SensorMessage | None:
        if not pb.HasField(field):  # type: ignore[arg-type]
            return None
        sub: sensor_pb2.Pose3D | sensor_pb2.Twist3D | sensor_pb2.Accel3D = getattr(pb, field)
        return from_proto(sub)

    est = EstimateData(
        pb.header.stamp_ns,
        pb.header.frame_id,
        pb.child_frame_id,
        pb.filter,
        pb.motion_model,
        names,
        _readonly(np.array(pb.state, dtype=np.float64)),
        cov_names,
        _readonly(
            np.array(pb.covariance, dtype=np.float64).reshape(len(cov_names), len(cov_names))
            if len(pb.covariance) == len(cov_names) ** 2
            else np.array(pb.covariance, dtype=np.float64)
        ),
        view("pose"),
        view("twist"),
        view("accel"),
        EstimateFlag(pb.status),
        tuple(pb.missing_sensors),
        pb.measurements_fused,
        pb.measurements_rejected,
        pb.header.seq,
    )
    _validate(list(pb.state), list(pb.covariance), est)
    return est
