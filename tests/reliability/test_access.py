"""Issue 15, item 5: who may do what in CURVE mode, against real sockets and a real directory
process.

- a filter's ``set_pose`` and ``reset`` obey only the keys ``security.control`` grants;
- the directory refuses registrations (and refreshes) a key may not hold (``security.allow``);
- the tools key health by the authenticated publisher, not the name a status claims;
- ``security.subscribers`` keeps a topic from keys it does not list;
- keys folders and key files others may write are refused; ``keys_dir`` is relative to the
  configuration file.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from tests.support.procs import start_directory
from vind.config import VindConfig, load_config, load_config_text
from vind.errors import DirectoryError, SecurityError
from vind.msg import Header, MessageKind, NodeStatus, sensor_message
from vind.node import Node, NodeOptions
from vind.node.runtime import FilterNode, node_options
from vind.node.status import HEALTH_ERROR
from vind.transport import (
    DirectoryClient,
    DirectoryOptions,
    SecurityOptions,
    TransportOptions,
    generate_keys,
)
from vind.transport.inspection import ToolSession
from vind.transport.options import STATUS_TOPIC
from vind.transport.security import Keyring

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]

NAMES = ("directory", "f", "ops", "rogue", "viewer", "cam", "vind-tool")

CONFIG = """\
version: 1
security:
  enabled: true
  keys_dir: %(keys)s
  control: [ops]
  subscribers: {pose: [f, viewer]}
topology:
  sensors:
    pose: {message: Pose2D, consumers: {f: measurement}}
  filters:
    f: {}
parameters:
  sensors:
    pose:
      rate_hz: 10
      driver: {kind: replay}
      use_message_covariance: true
  filters:
    f:
      motion_model: cv2d
      process_noise: {diagonal: [1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3, 1.0e-3]}
      initial_covariance: {diagonal: [10, 10, 1, 1, 1, 1]}
      output_rate_hz: 20
"""

FAST = TransportOptions(
    reconnect_ivl_s=0.05,
    reconnect_ivl_max_s=0.2,
    heartbeat_ivl_s=0.2,
    heartbeat_timeout_s=0.6,
    heartbeat_ttl_s=0.6,
)


@pytest.fixture(scope="module")
def keys(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("keys")
    d.chmod(0o700)
    for name in NAMES:
        generate_keys(d, name)
    return d


@pytest.fixture(scope="module")
def config(keys: Path) -> VindConfig:
    return load_config_text(CONFIG % {"keys": keys}, "access.yaml")


def _directory(keys: Path, *extra: str) -> tuple[Any, str]:
    return start_directory(ttl_s=2.0, extra=["--secure", "--keys-dir", str(keys), *extra])


def _opts(keys: Path, endpoint: str, **security: Any) -> NodeOptions:
    """A node's options of its own: what a hostile process would use (no policy of ours)."""
    return NodeOptions(
        transport=FAST,
        directory=DirectoryOptions(
            endpoint=endpoint, ttl_s=2.0, refresh_s=0.3, request_timeout_s=0.3, retries=1
        ),
        security=SecurityOptions(enabled=True, keys_dir=keys, **security),
        status_period_s=0.2,
    )


def _wait(pred: Callable[[], bool], timeout_s: float = 20.0, what: str = "") -> None:
    deadline = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.02)


@pytest.fixture
def nodes() -> Iterator[list[Node]]:
    started: list[Node] = []
    yield started
    for n in started:
        n.close()


def _pose2d(x: float) -> Any:
    return sensor_message(
        MessageKind.POSE2D, time.time_ns(), [x, -x, 0.25], np.eye(3) * 1e-4, source_id="test"
    )


def test_set_pose_and_reset_obey_only_granted_keys(
    keys: Path,
    config: VindConfig,
    nodes: list[Node],
    record_property: Callable[[str, object], None],
) -> None:
    # a directory without the run's policy: the filter node itself must refuse what it is sent
    proc, endpoint = _directory(keys)
    try:
        f = Node("f", node_options(config, directory_endpoint=endpoint, status_period_s=0.2))
        nodes.append(f)
        fn = FilterNode(f, config, "f")
        x0 = fn.core.belief.x.copy()
        rogue = Node("rogue", _opts(keys, endpoint))
        ops = Node("ops", _opts(keys, endpoint))
        nodes += [rogue, ops]
        bad_pose = rogue.publisher("f/set_pose", MessageKind.POSE2D)
        bad_reset = rogue.publisher("f/reset", Header)
        good_pose = ops.publisher("f/set_pose", MessageKind.POSE2D)
        for n in (f, rogue, ops):
            n.start()
        _wait(lambda: bad_pose.subscriber_count() > 0, what="the filter to connect to rogue")
        _wait(lambda: good_pose.subscriber_count() > 0, what="the filter to connect to ops")
        for _ in range(20):
            bad_pose.publish(_pose2d(100.0))
            bad_reset.publish_raw(Header(stamp_ns=time.time_ns()))
            time.sleep(0.01)
        _wait(
            lambda: f.rejected_by_reason().get("unauthorised", 0) >= 40,
            what="40 unauthorised refusals",
        )
        x = fn.core.belief.x
        assert np.array_equal(x, x0), "a refused set_pose moved the filter"
        good_pose.publish(_pose2d(5.0))
        _wait(lambda: abs(fn.core.belief.x[0] - 5.0) < 1e-9, what="the granted set_pose")
        assert fn.core.belief.x[1] == pytest.approx(-5.0)
        # rogue's reset stays refused: the pose ops set holds
        for _ in range(10):
            bad_reset.publish_raw(Header(stamp_ns=time.time_ns()))
        _wait(lambda: f.rejected_by_reason()["unauthorised"] >= 50, what="50 refusals")
        assert fn.core.belief.x[0] == pytest.approx(5.0)
        assert "'rogue' may not publish 'f/" in " ".join(
            s.subscriber.stats.last_error for s in f.subscriptions
        )
        refused = f.rejected_by_reason()["unauthorised"]
        record_property(
            "figures", f"{refused} set_pose/reset from an ungranted key refused, 1 granted applied"
        )
    finally:
        proc.close()


def test_directory_refuses_what_a_key_may_not_hold(
    tmp_path: Path,
    keys: Path,
    nodes: list[Node],
    record_property: Callable[[str, object], None],
) -> None:
    cfg = tmp_path / "access.yaml"
    cfg.write_text(CONFIG % {"keys": keys} + "  \n", encoding="utf-8")
    proc, endpoint = _directory(keys, "--config", str(cfg))
    try:
        rogue = Node("rogue", _opts(keys, endpoint))
        ops = Node("ops", _opts(keys, endpoint))
        nodes += [rogue, ops]
        rogue.publisher("f/reset", Header)
        ops.publisher("f/set_pose", MessageKind.POSE2D)
        rogue.start()
        ops.start()
        dopts = DirectoryOptions(endpoint=endpoint, request_timeout_s=0.5, retries=2)
        sec = SecurityOptions(enabled=True, keys_dir=keys, key_name="vind-tool")
        with DirectoryClient(dopts, security=sec, name="vind-tool", transport=FAST) as tool:

            def registered() -> set[str]:
                return {n.name for n in tool.list_nodes()}

            _wait(lambda: "ops" in registered(), what="ops to register")
            time.sleep(1.0)  # several of rogue's refreshes and re-registrations
            assert "rogue" not in registered()
            (entry,) = tool.lookup("f/reset")
            assert not entry.publishers
            (entry,) = tool.lookup("f/set_pose")
            assert [p.node for p in entry.publishers] == ["ops"]
            # the refusal names the policy; a refresh of another node's registration is refused
            with pytest.raises(
                DirectoryError, match="authenticated as 'vind-tool', cannot refresh"
            ):
                tool.refresh("ops", ops.instance)
        assert rogue.directory is not None
        assert "may not publish 'f/reset'" in rogue.directory.last_error
        record_property(
            "figures",
            f"rogue's registration with f/reset refused, {rogue.directory.registrations} "
            "accepted; f/set_pose lists only ops; a refresh under another key's name refused",
        )
    finally:
        proc.close()


def test_tools_key_health_by_the_authenticated_publisher(
    keys: Path, nodes: list[Node], record_property: Callable[[str, object], None]
) -> None:
    proc, endpoint = _directory(keys)
    try:
        f = Node("f", _opts(keys, endpoint))
        liar = Node("viewer", dataclasses.replace(_opts(keys, endpoint), status_period_s=0.0))
        nodes += [f, liar]
        fake = liar.publisher(STATUS_TOPIC, NodeStatus)
        for n in (f, liar):
            n.start()
        sec = SecurityOptions(enabled=True, keys_dir=keys, key_name="vind-tool")
        with ToolSession(endpoint, security=sec) as tools:
            stop = time.monotonic() + 30.0
            while True:
                # the liar reports "f" in ERROR, again and again
                fake.publish_raw(
                    NodeStatus(node="f", health=HEALTH_ERROR, last_error="f is broken (lie)")
                )
                summaries = {s.name: s for s in tools.nodes(status_wait_s=1.0)}
                # both registered (the liar too), and f's own status heard
                if "viewer" in summaries and summaries.get("f") and summaries["f"].health != "?":
                    break
                assert time.monotonic() < stop, "no status of f"
            # f's own status (OK, or DEGRADED while it starts), never the ERROR the lie claims
            assert summaries["f"].health in ("OK", "DEGRADED"), summaries["f"]
            assert "lie" not in summaries["f"].last_error
            assert summaries["viewer"].health == "?"  # its lie is not its own health either
            record_property(
                "figures",
                f"{fake.seq} statuses naming f sent by another "
                "key: f shown as its own status says, the lie refused",
            )
    finally:
        proc.close()


def test_topic_subscribers_enforced_by_the_publisher(
    keys: Path,
    config: VindConfig,
    nodes: list[Node],
    record_property: Callable[[str, object], None],
) -> None:
    proc, endpoint = _directory(keys)
    try:
        # the camera runs with the configuration's options: pose -> [f, viewer]
        cam = Node("cam", node_options(config, directory_endpoint=endpoint))
        assert cam.options.security.subscribers_of("pose") == frozenset({"f", "viewer"})
        viewer = Node("viewer", _opts(keys, endpoint))
        rogue = Node("rogue", _opts(keys, endpoint))
        nodes += [cam, viewer, rogue]
        pub = cam.publisher("pose", MessageKind.POSE2D)
        got: dict[str, list[object]] = {"viewer": [], "rogue": []}
        viewer.subscribe("pose", got["viewer"].append, MessageKind.POSE2D)
        rogue.subscribe("pose", got["rogue"].append, MessageKind.POSE2D)
        for n in (cam, viewer, rogue):
            n.start()
        _wait(lambda: pub.subscriber_count() >= 1, what="viewer to connect")
        deadline = time.monotonic() + 20.0
        while len(got["viewer"]) < 50:
            assert time.monotonic() < deadline, "viewer received too little"
            pub.publish(_pose2d(1.0))
            time.sleep(0.01)
        for _ in range(50):
            pub.publish(_pose2d(1.0))
            time.sleep(0.005)
        assert got["rogue"] == []
        assert pub.subscriber_count() == 1
        assert cam._curve is not None and cam._curve._zap is not None
        assert cam._curve._zap.denied > 0  # rogue's handshakes, refused by cam's ZAP handler
        record_property(
            "figures",
            f"viewer (listed) received {len(got['viewer'])}, rogue (not listed) 0; "
            f"{cam._curve._zap.denied} handshakes refused by the publisher's ZAP handler",
        )
    finally:
        proc.close()


def test_writable_keys_refused_with_the_chmod_that_fixes_them(tmp_path: Path) -> None:
    d = tmp_path / "k"
    generate_keys(d, "a")
    d.chmod(0o775)
    with pytest.raises(SecurityError, match=rf"chmod go-w {d}$"):
        Keyring.load(d)
    d.chmod(0o755)
    (d / "a.key").chmod(0o666)
    with pytest.raises(SecurityError, match=r"public key writable by group or others.*chmod go-w"):
        Keyring.load(d)
    (d / "a.key").chmod(0o644)
    assert Keyring.load(d).names == {"a"}
    (d / "a.key_secret").chmod(0o660)
    with pytest.raises(SecurityError, match="chmod 600"):
        Keyring.load(d).load_secret("a")


def test_keys_dir_is_relative_to_the_configuration_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    site = tmp_path / "site"
    site.mkdir()
    (site / "sys.yaml").write_text(CONFIG % {"keys": "keys"}, encoding="utf-8")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    config = load_config(Path("..") / "site" / "sys.yaml")
    assert Path(config.security.keys_dir).resolve() == (site / "keys").resolve()
    assert node_options(config).security.keys_dir.is_absolute()


def test_a_node_of_the_configuration_may_not_publish_control_topics_ungranted(
    config: VindConfig,
) -> None:
    opts = node_options(config)
    opts = dataclasses.replace(opts, directory=DirectoryOptions(endpoint=None), status_period_s=0)
    assert opts.security.topic_publishers["f/set_pose"] == ("ops",)
    assert opts.security.topic_publishers["f/reset"] == ("ops",)
    with Node("cam", opts) as cam, pytest.raises(SecurityError, match="'f/set_pose'"):
        cam.publisher("f/set_pose", MessageKind.POSE2D)
    with Node("ops", opts) as ops:
        ops.publisher("f/set_pose", MessageKind.POSE2D)
        ops.publisher("f/reset", Header)


def test_unlisted_topics_closed_when_allow_unlisted_is_false(
    tmp_path: Path,
    keys: Path,
    nodes: list[Node],
    record_property: Callable[[str, object], None],
) -> None:
    """``security.allow_unlisted: false``: every topic of the configuration belongs to the node
    that runs it (the sensor ``pose`` to node ``pose``, the filter's to ``f``), and a topic the
    configuration does not know to nobody; every node's status topic stays open."""
    text = CONFIG.replace("  control: [ops]\n", "  control: [ops]\n  allow_unlisted: false\n")
    config = load_config_text(text % {"keys": keys}, "closed.yaml")
    policy = node_options(config).security
    assert not policy.open_unlisted
    assert policy.topic_publishers["pose"] == ("pose",)
    assert policy.topic_publishers["f"] == ("f",) and policy.topic_publishers["f/diagnostics"] == (
        "f",
    )
    assert policy.may_publish(STATUS_TOPIC, "rogue") and not policy.may_publish("extra", "f")
    cfg = tmp_path / "closed.yaml"
    cfg.write_text(text % {"keys": keys}, encoding="utf-8")
    proc, endpoint = _directory(keys, "--config", str(cfg))
    try:
        rogue = Node("rogue", _opts(keys, endpoint))  # a known key, a topic of the sensor's
        cam = Node("cam", _opts(keys, endpoint))  # a known key, a topic nobody declared
        viewer = Node("viewer", _opts(keys, endpoint))  # only the status every node sends
        nodes += [rogue, cam, viewer]
        rogue.publisher("pose", MessageKind.POSE2D)
        cam.publisher("extra", MessageKind.POSE2D)
        for n in (rogue, cam, viewer):
            n.start()
        dopts = DirectoryOptions(endpoint=endpoint, request_timeout_s=0.5, retries=2)
        sec = SecurityOptions(enabled=True, keys_dir=keys, key_name="vind-tool")
        with DirectoryClient(dopts, security=sec, name="vind-tool", transport=FAST) as tool:
            _wait(lambda: "viewer" in {n.name for n in tool.list_nodes()}, what="viewer")
            time.sleep(1.0)  # several refreshes and re-registrations of the refused two
            registered = {n.name for n in tool.list_nodes()}
        assert "rogue" not in registered and "cam" not in registered, registered
        assert rogue.directory is not None and cam.directory is not None
        assert "may not publish 'pose' (security.allow: pose)" in rogue.directory.last_error
        assert "may not publish 'extra' (not in security.allow" in cam.directory.last_error
        record_property(
            "figures",
            "allow_unlisted false: a known key refused the sensor's topic and an undeclared "
            "topic; a node publishing only its status registered",
        )
    finally:
        proc.close()
