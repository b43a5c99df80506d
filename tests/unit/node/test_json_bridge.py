"""The JSON bridge against a live estimate topic: frames a plain ZeroMQ SUB reads as JSON."""

from __future__ import annotations

import json
import threading
from typing import Any

import pytest
import zmq

from tests.support.estimates import STEP_NS, T0_NS, EstimateSource, expected_state
from vind.errors import ConfigError
from vind.node.json_bridge import JsonBridgeStats, json_frame, run_json_bridge
from vind.transport.inspection import ToolSession


def test_a_frame_puts_the_topic_first_compactly() -> None:
    frame = json_frame(
        "ekf", "vind.v1.Estimate", "ekf", 3, 99, {"header": {"stamp_ns": 2_500_000_000}}
    )
    assert frame.startswith(b'{"topic":"ekf",')
    d = json.loads(frame)
    assert (
        d["stamp_s"] == 2.5
        and d["seq"] == 3
        and d["message"]["header"]["stamp_ns"] == 2_500_000_000
    )
    assert json.loads(json_frame("t", "x", "p", 0, 0, {}))["stamp_s"] is None


def test_no_topic_or_a_repeated_one_is_refused() -> None:
    with EstimateSource() as src, ToolSession(src.endpoint, timeout_s=2.0) as session:
        with pytest.raises(ConfigError, match="at least one topic"):
            run_json_bridge(session, [], "tcp://127.0.0.1:0")
        with pytest.raises(ConfigError, match="named twice"):
            run_json_bridge(session, ["ekf", "ekf"], "tcp://127.0.0.1:0")
        with pytest.raises(ConfigError, match="cannot bind"):
            run_json_bridge(session, ["ekf"], "tcp://300.1.1.1:1", duration_s=0.1)


def test_estimates_arrive_as_json_with_their_values() -> None:
    got: list[dict[str, Any]] = []
    ready = threading.Event()
    stop = threading.Event()
    where: list[str] = []
    stats: list[JsonBridgeStats] = []
    with EstimateSource() as src, ToolSession(src.endpoint, timeout_s=2.0) as session:

        def bridge() -> None:
            def on_ready(ep: str) -> None:
                where.append(ep)
                ready.set()

            stats.append(
                run_json_bridge(
                    session,
                    ["ekf"],
                    "tcp://127.0.0.1:0",
                    on_ready=on_ready,
                    should_stop=stop.is_set,
                )
            )

        t = threading.Thread(target=bridge, daemon=True)
        t.start()
        assert ready.wait(10), "the bridge never bound"
        ctx = zmq.Context()
        sub = ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.LINGER, 0)
        sub.setsockopt(zmq.SUBSCRIBE, b'{"topic":"ekf",')
        sub.connect(where[0])
        try:
            while len(got) < 10:
                assert sub.poll(10_000), f"{len(got)} of 10 frames within 10 s"
                got.append(json.loads(sub.recv()))
        finally:
            sub.close(0)
            ctx.term()
            stop.set()
            t.join(10)
    assert stats and stats[0].forwarded["ekf"] >= 10 and stats[0].rejected["ekf"] == 0
    seqs = [g["seq"] for g in got]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    for g in got:
        k = g["seq"]
        m = g["message"]
        assert g["topic"] == "ekf" and g["type"] == "vind.v1.Estimate"
        assert m["header"]["stamp_ns"] == T0_NS + k * STEP_NS
        assert g["stamp_s"] == pytest.approx((T0_NS + k * STEP_NS) / 1e9)
        assert m["state_names"] == ["x", "y"] and m["state"] == list(expected_state(k))
        assert m["covariance"] == [0.01, 0.0, 0.0, 0.04]
