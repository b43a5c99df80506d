"""Issue 15: property-based fuzzing (Hypothesis) of the wire decoders and of a running filter
node. Bounded in CI (``VIND_FUZZ_EXAMPLES``, 60 by default; more with the variable)."""

from __future__ import annotations

import functools
import os
from collections.abc import Callable

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tests.reliability.test_time_and_estimate import _Rig
from vind.errors import MessageError
from vind.layouts import MESSAGE_LAYOUTS
from vind.msg import MessageKind, SensorMessage, sensor_message
from vind.msg.wire import decode, encode
from vind.node.inproc import InprocSystem
from vind.node.runtime import belief_healthy

EXAMPLES = int(os.environ.get("VIND_FUZZ_EXAMPLES", "60"))
KINDS = list(MESSAGE_LAYOUTS)

floats = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e-320, 1e-20, 1e50, 1e150, 1e300, -1e300, 1.7e308]),
)


def _valid(kind: MessageKind, stamp: int = 1) -> SensorMessage:
    lay = MESSAGE_LAYOUTS[kind]
    values = np.zeros(lay.value_size)
    if lay.has_quaternion:
        values[3] = 1.0
    if kind is MessageKind.RANGE:
        values[:] = [1.0, 1.0, 0.0, 0.0, 0.0]
    return sensor_message(kind, stamp, values, np.eye(lay.dim) * 0.1)


@settings(max_examples=EXAMPLES * 5, deadline=None)
@given(
    kind=st.sampled_from(KINDS),
    as_kind=st.sampled_from(KINDS),
    cut=st.integers(min_value=0, max_value=400),
    flips=st.lists(st.tuples(st.integers(0, 399), st.integers(0, 255)), max_size=6),
    junk=st.binary(max_size=64),
)
def test_decoders_never_raise_anything_but_message_error(
    kind: MessageKind,
    as_kind: MessageKind,
    cut: int,
    flips: list[tuple[int, int]],
    junk: bytes,
) -> None:
    # truncated, bit-flipped, padded frames of a valid message, decoded as its own kind or
    # another (a wrong type): a MessageError, or a message that is itself valid
    data = bytearray(encode(_valid(kind)))
    for pos, byte in flips:
        if data:
            data[pos % len(data)] ^= byte
    payload = bytes(data[:cut]) + junk
    try:
        m = decode(as_kind, payload)
    except MessageError:
        return
    assert decode(as_kind, encode(m)).kind is as_kind  # what was accepted round-trips


def _more_than(rig: _Rig, n: int) -> bool:
    return rig.received() > n


stamp_offsets = st.one_of(
    st.sampled_from(
        [-(10**18), -3600 * 10**9, -(10**9), 0, 0, 10**6, 5 * 10**8, 2 * 10**9, 3600 * 10**9]
    ),
    st.integers(min_value=-(10**10), max_value=10**10),
)


def test_a_running_filter_node_keeps_a_finite_positive_definite_estimate(
    record_property: Callable[[str, object], None],
) -> None:
    with InprocSystem(status_period_s=0) as system:
        rig = _Rig(system)
        base = rig.node.clock.now_ns()
        tried = [0, 0]  # built and published, refused at construction

        @settings(
            max_examples=EXAMPLES,
            deadline=None,
            suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
        )
        @given(
            batch=st.lists(
                st.tuples(
                    stamp_offsets,
                    st.tuples(floats, floats, floats),
                    st.tuples(floats, floats, floats),
                    st.floats(min_value=-1.5, max_value=1.5),
                    st.integers(min_value=0, max_value=7),
                    st.integers(min_value=0, max_value=3),
                ),
                min_size=1,
                max_size=12,
            )
        )
        def run(
            batch: list[tuple[int, tuple[float, ...], tuple[float, ...], float, int, int]],
        ) -> None:
            sent = 0
            for offset, values, variances, rho, mask, seq in batch:
                cov = np.diag(np.abs(np.array(variances)))
                with np.errstate(over="ignore", invalid="ignore"):  # huge variances: inf
                    cov[0, 1] = cov[1, 0] = rho * np.sqrt(cov[0, 0] * cov[1, 1])
                stamp = max(0, base + offset)
                try:
                    msg = sensor_message(
                        MessageKind.POSE2D, stamp, list(values), cov, mask=mask or 7, seq=seq
                    )
                except (MessageError, ValueError, OverflowError, FloatingPointError):
                    tried[1] += 1
                    continue
                before = rig.received()
                rig.pub.publish(msg)
                sent += 1
                tried[0] += 1
                system.spin_until(functools.partial(_more_than, rig, before), timeout_s=10)
            # no input may make the belief unhealthy: checked before the node's own check
            # (which would re-initialise it), and that check must find nothing to recover
            b = rig.fn.core.belief
            assert belief_healthy(b.x, b.P), (b.x, np.linalg.eigvalsh(b.P))
            rig.fn.publish_estimate()  # as the node's timer does
            assert rig.fn.recoveries == 0

        run()
        record_property(
            "figures",
            f"{tried[0]} messages fused or refused by the node, {tried[1]} refused at "
            f"construction; refused by reason {rig.node.rejections}; 0 crashes",
        )
